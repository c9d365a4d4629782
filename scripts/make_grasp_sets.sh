#!/usr/bin/env bash
# Regenerates the committed candidate grasp sets (fixed seeds): the cuboid with 200 stable
# grasps, the cube with 100 and the other 12 evaluation objects with 60 each.
set -euo pipefail
cd "$(dirname "$0")/.."
drake-dex grasps plan --object cuboid --num 200 --seed 0 --out models/grasps/cuboid.npz --json models/grasps/cuboid_stats.json
drake-dex grasps plan --object cube --num 100 --seed 0 --out models/grasps/cube.npz --json models/grasps/cube_stats.json
for name in box_flat cylinder_short cylinder_long capsule ellipsoid sphere ellipsoid_flat \
            l_shape t_shape cross mug bent_bar; do
  drake-dex grasps plan --object "$name" --num 60 --seed 0 --out "models/grasps/$name.npz" \
    --json "models/grasps/${name}_stats.json"
done
