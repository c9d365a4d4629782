# Fingertip (precision) grasps of the cuboid, for in-hand reorientation:
#   drake-dex grasps plan --object cuboid --config sims/grasps_cuboid_fingertips.yaml \
#     --num 100 --seed 0 --out models/grasps/cuboid_fingertips.npz
# The default candidates mostly hold the cuboid against the knuckle links (enveloping
# grasps). A scripted in-grasp rotation controller that sees the true pose
# (`drake-dex inhand eval --policy in-grasp`) reached none of 80 goals 0.4-0.8 rad away
# from them, against 5 of 80 from these grasps (half of its trials drop the object).
planner:
  fingertips_only: true
  # Fingertip grasps hold the object between the thumb and the opposing fingers, centred
  # (their object centres lie at H y -0.01..0.03 m): sampling far out toward +y is wasted.
  y_range: [-0.02, 0.035]
max_batches: 400
