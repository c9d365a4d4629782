#!/usr/bin/env bash
# Remakes the committed results of the shape-conditioned agent (models/agents/shapes) in
# docs/results/shapes/: its evaluation on the cuboid against holding still, and the
# grasp-selection strategies on the 13 evaluation objects (the paper's 0-7 in distribution,
# 8-12 out; 50 trials per strategy and object, 650 per strategy pooled). About 20 minutes on
# 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
out=docs/results/shapes
mkdir -p "$out"
drake-dex inhand eval --agent shapes --object cuboid --trials 400 --seed 0 --json "$out/eval_cuboid.json"
drake-dex experiment strategies --agent shapes --objects all --trials 50 --seed 0 \
  --out "$out" --json "$out/strategies_summary.json"
