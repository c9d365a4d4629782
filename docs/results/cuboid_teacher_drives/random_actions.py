"""White-noise joint-target deltas, no selection: does shaking the object at the sampling
planner's action size turn it? Per joint, the driving planner's labels have a standard
deviation of about 0.46 action units (a variance of 2.67 summed over 12 joints).

    python docs/results/cuboid_teacher_drives/random_actions.py   (about 1 min on one core)

Writes random_actions.json beside this file: success and drops on the first 64 seed-0
uniform trials' draw (`evaluation_trials(..., 64, seed=0)`), judged at the first entry.
"""

import json
from pathlib import Path

import numpy as np

from drake_dex.io import atomic_write
from drake_dex.learning.agent import InHandAgent
from drake_dex.learning.evaluation import (
    evaluation_env_config,
    evaluation_trials,
    run_scripted,
    wilson_interval,
)
from drake_dex.learning.inhand_env import InHandEnv

SIGMA, TRIALS = 0.46, 64


def main() -> None:
    agent = InHandAgent.load("cuboid_distill_fresh")
    _, trials = evaluation_trials(agent, "cuboid", TRIALS, seed=0)
    config = evaluation_env_config(agent, 8, 0)
    config.grasps = str(agent.grasp_file("cuboid"))
    env = InHandEnv(config)
    rng = np.random.default_rng(1)

    def policy(obs: np.ndarray) -> np.ndarray:
        return np.clip(SIGMA * rng.standard_normal((len(obs), 12)), -1.0, 1.0)

    outcomes = run_scripted(env, policy, trials, seed=0, progress=False)
    successes, drops = int(outcomes["success"].sum()), int(outcomes["drop"].sum())
    result = {
        "sigma": SIGMA,
        "trials": TRIALS,
        "success_rate": successes / TRIALS,
        "success_rate_ci95": wilson_interval(successes, TRIALS),
        "drop_rate": drops / TRIALS,
        "drop_rate_ci95": wilson_interval(drops, TRIALS),
    }
    print(result)
    out = Path(__file__).with_name("random_actions.json")
    atomic_write(out, lambda f: json.dump(result, f, indent=2))


if __name__ == "__main__":
    main()
