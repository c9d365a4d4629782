"""How far must a finger's targets open before it leaves the cuboid? The squeeze q_d - q of
each actuated joint after 0.5 s of holding still, from 32 grasps of the agent's env (4
resets of 8 copies, seeds 0-3, each episode's physics randomised as in training), in policy
steps at the env's action scale (the most a target moves in a step). Writes
grasp_squeeze.json here; what `PredictiveSamplingConfig.gaits` is sized by.

    python docs/results/in_grasp_reach/grasp_squeeze.py   (1 minute)
"""

from dataclasses import replace
from pathlib import Path

import numpy as np

from drake_dex.io import write_json
from drake_dex.learning.agent import InHandAgent
from drake_dex.learning.inhand_env import InHandEnv

HERE = Path(__file__).parent
JOINTS = ("abduction", "knuckle", "middle")  # each finger's actuated joints, in action order


def main() -> None:
    config = replace(InHandAgent.load("cuboid_dagger_tau_uniform").config.env, num_copies=8)
    env = InHandEnv(config)
    squeeze = []
    for seed in range(4):
        env.reset(seed=seed)
        env.simulate(env.joint_targets(), 10 * config.policy_period)  # 0.5 s holding still
        q, _, _ = env.plant_state()  # the true actuated joint angles (N, 12)
        squeeze.append(env.joint_targets() - q)
    s = np.concatenate(squeeze).reshape(-1, 4, 3)  # (grasps, finger, joint)
    flexion = s[:, :, 1:].max(axis=2)  # each finger's larger flexion squeeze
    summary = {
        "grasps": len(s),
        "action_scale_rad": config.action_scale,
        "squeeze_median_rad": {name: float(np.median(s[:, :, j])) for j, name in enumerate(JOINTS)},
        "finger_flexion_squeeze_rad": {
            "median": float(np.median(flexion)),
            "quartiles": np.percentile(flexion, [25, 75]).tolist(),
            "max": float(flexion.max()),
        },
        "steps_to_unload_median": float(np.median(flexion) / config.action_scale),
    }
    write_json(HERE / "grasp_squeeze.json", summary)
    print(summary)


if __name__ == "__main__":
    main()
