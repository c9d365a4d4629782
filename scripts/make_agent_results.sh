#!/usr/bin/env bash
# Remakes the committed results of a cuboid agent (default cuboid_fingertips) in
# docs/results/AGENT/: the evaluations against holding still and the scripted in-grasp
# baseline (curriculum and uniform goals), the grasp-selection strategies (1,000 trials each)
# and the critic-score correlation (uniform and stratified goals). About 25 minutes on 2
# cores. With `scoring`, only the strategies and the correlation (about 16 minutes): for an
# agent whose critic alone was refit (`drake-dex inhand fit-critic`), whose evaluations are
# those of the agent it was refit from.
#   bash scripts/make_agent_results.sh [AGENT] [scoring]
set -euo pipefail
cd "$(dirname "$0")/.."
agent=${1:-cuboid_fingertips}
out=docs/results/$agent
mkdir -p "$out"
if [[ "${2:-}" != "scoring" ]]; then
  drake-dex inhand eval --agent $agent --trials 400 --seed 0 --goal-angles 0.4 0.8 \
    --in-grasp-baseline --json "$out/eval_curriculum_goals.json"
  drake-dex inhand eval --agent $agent --trials 400 --seed 0 --in-grasp-baseline \
    --json "$out/eval.json"
fi
drake-dex experiment strategies --agent $agent --objects cuboid --trials 1000 --seed 0 \
  --out "$out" --json "$out/strategies_summary.json"
drake-dex experiment correlation --agent $agent --object cuboid --seed 0 --pairs 40 \
  --repeats 10 --out "$out" --json "$out/correlation_summary.json"
drake-dex experiment correlation --agent $agent --object cuboid --seed 0 --pairs 40 \
  --repeats 10 --goals stratified --out "$out/correlation_stratified" \
  --json "$out/correlation_stratified/summary.json"
