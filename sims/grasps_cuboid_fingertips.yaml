# Fingertip (precision) grasps of the cuboid, for in-hand reorientation:
#   drake-dex grasps plan --object cuboid --config sims/grasps_cuboid_fingertips.yaml \
#     --num 100 --seed 0 --out models/grasps/cuboid_fingertips.npz
# The default candidates mostly hold the cuboid against the knuckle links (enveloping
# grasps). On 400 goals 0.4-0.8 rad from the grasp, the scripted in-grasp rotation that
# sees the true pose (`drake-dex inhand eval ... --goal-angles 0.4 0.8 --in-grasp-baseline`)
# succeeds 0.68 of the time from these grasps (drops 0.135) against 0.25 (drops 0.27) from
# the default ones.
planner:
  fingertips_only: true
  # Fingertip grasps hold the object between the thumb and the opposing fingers, centred
  # (their object centres lie at H y -0.01..0.03 m): sampling far out toward +y is wasted.
  y_range: [-0.02, 0.035]
max_batches: 400
