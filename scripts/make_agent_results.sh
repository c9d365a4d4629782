#!/usr/bin/env bash
# Remakes the committed results of a cuboid agent (default cuboid_fingertips) in
# docs/results/AGENT/: the evaluations against holding still and the scripted in-grasp
# baseline (curriculum and uniform goals), the grasp-selection strategies (1,000 trials each)
# and the critic-score correlation (uniform and stratified goals). About 25 minutes on 2
# cores. With `scoring`, only the strategies and the correlation (about 16 minutes): for an
# agent whose critic alone was refit (`drake-dex inhand fit-critic`), whose evaluations are
# those of the agent it was refit from. With `scoring-at-tau`, the same judged by the paper's
# protocol (`--success-at-tau`: within 0.4 rad after the goal's 10 s), in docs/results/AGENT/at_tau/
# (about 25 minutes: every held trial runs its full 10 s). A third argument STOP_ANGLE [rad]
# stops the agent while its estimate is that near the goal (`--stop-angle`), in
# docs/results/AGENT/at_tau_stop_STOP_ANGLE/ with `scoring-at-tau`.
#   bash scripts/make_agent_results.sh [AGENT] [scoring | scoring-at-tau] [STOP_ANGLE]
set -euo pipefail
cd "$(dirname "$0")/.."
agent=${1:-cuboid_fingertips}
mode=${2:-}
stop=${3:-}
out=docs/results/$agent
protocol=()
if [[ "$mode" == "scoring-at-tau" ]]; then
  out=$out/at_tau
  protocol=(--success-at-tau)
fi
if [[ -n "$stop" ]]; then
  out=${out}_stop_$stop
  protocol+=(--stop-angle "$stop")
fi
mkdir -p "$out"
if [[ "$mode" != scoring* ]]; then
  drake-dex inhand eval --agent $agent --trials 400 --seed 0 --goal-angles 0.4 0.8 \
    --in-grasp-baseline --json "$out/eval_curriculum_goals.json"
  drake-dex inhand eval --agent $agent --trials 400 --seed 0 --in-grasp-baseline \
    --json "$out/eval.json"
fi
drake-dex experiment strategies --agent $agent --objects cuboid --trials 1000 --seed 0 \
  "${protocol[@]}" --out "$out" --json "$out/strategies_summary.json"
drake-dex experiment correlation --agent $agent --object cuboid --seed 0 --pairs 40 \
  --repeats 10 "${protocol[@]}" --out "$out" --json "$out/correlation_summary.json"
drake-dex experiment correlation --agent $agent --object cuboid --seed 0 --pairs 40 \
  --repeats 10 --goals stratified "${protocol[@]}" --out "$out/correlation_stratified" \
  --json "$out/correlation_stratified/summary.json"
