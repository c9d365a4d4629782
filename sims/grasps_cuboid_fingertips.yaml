# Fingertip (precision) grasps of the cuboid, for in-hand reorientation:
#   drake-dex grasps plan --object cuboid --config sims/grasps_cuboid_fingertips.yaml \
#     --num 100 --seed 0 --out models/grasps/cuboid_fingertips.npz
# The default candidates hold the cuboid against the knuckle links (enveloping grasps); a
# scripted in-grasp rotation controller with the true pose reached none of 24 goals
# 0.4-0.8 rad away from them, against 8 of 40 from fingertip grasps.
planner:
  fingertips_only: true
  # Fingertip grasps hold the object between the thumb and the opposing fingers, centred
  # (their object centres lie at H y -0.01..0.03 m): sampling far out toward +y is wasted.
  y_range: [-0.02, 0.035]
max_batches: 400
