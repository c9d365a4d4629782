#!/usr/bin/env bash
# Regenerates the committed candidate grasp sets (fixed seeds): the cuboid with 200 stable
# grasps, the cube with 100, bent_bar with 30 and the other 11 evaluation objects with 60.
set -euo pipefail
cd "$(dirname "$0")/.."
drake-dex grasps plan --object cuboid --num 200 --seed 0 --out models/grasps/cuboid.npz --json models/grasps/cuboid_stats.json
drake-dex grasps plan --object cube --num 100 --seed 0 --out models/grasps/cube.npz --json models/grasps/cube_stats.json
for name in box_flat cylinder_short cylinder_long capsule ellipsoid sphere ellipsoid_flat \
            l_shape t_shape cross mug; do
  drake-dex grasps plan --object "$name" --num 60 --seed 0 --out "models/grasps/$name.npz" \
    --json "models/grasps/${name}_stats.json"
done
# The bent bar is hard to grasp (9 % of planned grasps are stable): 30.
drake-dex grasps plan --object bent_bar --num 30 --seed 0 --out models/grasps/bent_bar.npz --json models/grasps/bent_bar_stats.json
