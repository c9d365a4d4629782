"""How much of the sampling planner's action at a step its previous action predicts, acting as
the policy (so along its own trajectory, as a driving teacher labels), for the warm-started
planner with per-step noise (the 0.25 planner of ../in_grasp_reach/) and with one knot (each
sampled perturbation held over the horizon, so a plan carries a held action).

    python docs/results/cuboid_teacher_drives/plan_memory.py   (about 20 min on one core)

Writes plan_memory.json beside this file: for each planner, over the first `STEPS` steps of
8 uniform trials (one env of 8 copies), the label variance summed over the 12 joints, the
residual of the least-squares prediction of a_t from a_{t-1} (same copy), R^2 = 1 - residual
/ variance, and the trials' success and drops.
"""

import json
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
from label_memory import lag_one  # this folder's script, on the path when run as one

from drake_dex.io import atomic_write
from drake_dex.learning.agent import InHandAgent
from drake_dex.learning.evaluation import evaluation_env_config, evaluation_trials, run_scripted
from drake_dex.learning.inhand_env import InHandEnv
from drake_dex.learning.predictive_sampling import PredictiveSampling, PredictiveSamplingConfig

STEPS = 60
PLANNERS = {
    "warm start, per-step noise (0.25 planner)": PredictiveSamplingConfig(
        horizon=8, terminal_cost=True
    ),
    "warm start, one knot": PredictiveSamplingConfig(horizon=8, terminal_cost=True, knots=1),
}


def recording(
    planner: PredictiveSampling, actions: list[np.ndarray]
) -> Callable[[np.ndarray], np.ndarray]:
    """The planner as a policy, keeping its first `STEPS` actions in `actions`."""

    def policy(obs: np.ndarray) -> np.ndarray:
        action = planner(obs)
        if len(actions) < STEPS:
            actions.append(action)
        return action

    return policy


def main() -> None:
    agent = InHandAgent.load("cuboid_distill_fresh")
    _, trials = evaluation_trials(agent, "cuboid", 8, seed=0)
    results = {}
    for name, planner_config in PLANNERS.items():
        config = evaluation_env_config(agent, 8, 0)
        config.grasps = str(agent.grasp_file("cuboid"))
        env = InHandEnv(config)
        planner = PredictiveSampling(env, replace(planner_config, seed=0))
        actions: list[np.ndarray] = []
        outcomes = run_scripted(env, recording(planner, actions), trials, seed=0, progress=False)
        results[name] = {
            **{k: v for k, v in lag_one([np.stack(actions)]).items() if k != "pairs"},
            "success": float(np.mean(outcomes["success"])),
            "drops": float(np.mean(outcomes["drop"])),
            "trials": len(trials),
            "steps": STEPS,
        }
        print(name, results[name])
    out = Path(__file__).with_name("plan_memory.json")
    atomic_write(out, lambda f: json.dump(results, f, indent=2))


if __name__ == "__main__":
    main()
