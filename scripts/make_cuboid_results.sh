#!/usr/bin/env bash
# Remakes the committed results of the cuboid agent (models/agents/cuboid) in
# docs/results/cuboid/: the evaluation against holding still, the grasp-selection strategies
# (1,000 trials each) and the critic-score correlation (uniform and stratified goals). About
# 32 minutes on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
out=docs/results/cuboid
mkdir -p "$out"
drake-dex inhand eval --agent cuboid --trials 400 --seed 0 --json "$out/eval.json"
drake-dex experiment strategies --agent cuboid --objects cuboid --trials 1000 --seed 0 \
  --out "$out" --json "$out/strategies_summary.json"
drake-dex experiment correlation --agent cuboid --object cuboid --seed 0 --pairs 40 \
  --repeats 10 --out "$out" --json "$out/correlation_summary.json"
drake-dex experiment correlation --agent cuboid --object cuboid --seed 0 --pairs 40 \
  --repeats 10 --goals stratified --out "$out/correlation_stratified" \
  --json "$out/correlation_stratified/summary.json"
