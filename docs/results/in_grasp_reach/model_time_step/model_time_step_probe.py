"""Can the sampling planner's model step at 25 ms instead of the env's 1/60 s (the training
and evaluation env's step, `sims/train_cuboid.yaml`)? Four cuboid copies at 1/60 s with the
default randomisation, moved by 4 random policy steps; from each one's state, 16 random
action sequences of 8 policy steps (0.4 s, the planner's horizon; normal noise 0.3, clipped)
rolled out in model copies stepping at 1/60 s, 10 ms and 25 ms, and at 1/60 s with the
friction range's two ends (0.7, 1.1) in place of the episode's. Against the 1/60 s rollouts:
the object's rotation and position differences at the end, the wall time, and how alike the
16 sequences rank by their distance to a random goal (Spearman, per start state) and whether
the cheapest is the same: what the planner acts on.

    python docs/results/in_grasp_reach/model_time_step/model_time_step_probe.py
"""

import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation
from scipy.stats import spearmanr

from drake_dex.geometry import rotation_distance
from drake_dex.io import atomic_write
from drake_dex.learning.inhand_env import InHandEnv, InHandEnvConfig
from drake_dex.learning.model_copies import ModelCopies

STARTS, SEQUENCES, HORIZON, SEED = 4, 16, 8, 0
TIME_STEPS = (1.0 / 60.0, 0.01, 0.025)
FRICTION_ENDS = (0.7, 1.1)

env = InHandEnv(
    InHandEnvConfig(object="cuboid", num_copies=STARTS, max_goals=1, time_step=TIME_STEPS[0])
)
env.reset(seed=3)
rng = np.random.default_rng(SEED)
for _ in range(4):
    env.step(rng.uniform(-0.3, 0.3, (STARTS, 12)))
starts = [env.copy_state(k) for k in range(STARTS)]
sequences = rng.normal(0.0, 0.3, (SEQUENCES, HORIZON, 12)).clip(-1.0, 1.0)
R_HG = Rotation.random(STARTS, random_state=1).as_matrix()


def rollouts(time_step: float, friction: float | None = None) -> tuple[np.ndarray, float]:
    """(STARTS, SEQUENCES, 4, 4) the object's pose in H after the sequences, and the wall time."""
    model = ModelCopies(replace(env.config, num_copies=SEQUENCES, time_step=time_step))
    model.reset(seed=SEED)
    ends, start_time = [], time.perf_counter()
    for state in starts:
        for j in range(SEQUENCES):
            model.set_copy_state(
                j, state if friction is None else replace(state, friction=friction)
            )
        q_desired = np.tile(state.q_desired, (SEQUENCES, 1))
        for h in range(HORIZON):
            q_desired = q_desired + model.config.action_scale * sequences[:, h]
            X_HO = model.simulate(q_desired, model.config.policy_period)
            q_desired = model.joint_targets()
        ends.append(X_HO)
    return np.array(ends), time.perf_counter() - start_time


def goal_distances(X_HO: np.ndarray) -> np.ndarray:
    """(STARTS, SEQUENCES) each rollout's end distance to its start state's goal."""
    return np.array(
        [
            rotation_distance(X_HO[i, :, :3, :3], np.broadcast_to(R_HG[i], (SEQUENCES, 3, 3)))
            for i in range(STARTS)
        ]
    )


def compare(X_HO: np.ndarray, X_HO_ref: np.ndarray) -> dict:
    rotation = rotation_distance(
        X_HO[..., :3, :3].reshape(-1, 3, 3), X_HO_ref[..., :3, :3].reshape(-1, 3, 3)
    )
    position = np.linalg.norm(X_HO[..., :3, 3] - X_HO_ref[..., :3, 3], axis=-1).ravel()
    costs, costs_ref = goal_distances(X_HO), goal_distances(X_HO_ref)
    return {
        "rotation_difference_median_rad": float(np.median(rotation)),
        "rotation_difference_p90_rad": float(np.percentile(rotation, 90)),
        "position_difference_median_m": float(np.median(position)),
        "position_difference_p90_m": float(np.percentile(position, 90)),
        "spearman_per_start": [float(spearmanr(costs[i], costs_ref[i])[0]) for i in range(STARTS)],
        "same_cheapest_per_start": [
            bool(np.argmin(costs[i]) == np.argmin(costs_ref[i])) for i in range(STARTS)
        ],
    }


X_HO_ref, seconds_ref = rollouts(TIME_STEPS[0])
result = {
    "rollouts": STARTS * SEQUENCES,
    "horizon_s": HORIZON * env.config.policy_period,
    "reference_time_step_s": TIME_STEPS[0],
    "reference_wall_s": seconds_ref,
    "reference_rotation_over_the_rollout_median_rad": float(
        np.median(
            rotation_distance(
                X_HO_ref[..., :3, :3].reshape(-1, 3, 3),
                np.repeat([state.X_HO[:3, :3] for state in starts], SEQUENCES, axis=0),
            )
        )
    ),
    "time_steps": {},
}
for time_step in TIME_STEPS[1:]:
    X_HO, seconds = rollouts(time_step)
    result["time_steps"][f"{time_step:.4f}"] = compare(X_HO, X_HO_ref) | {"wall_s": seconds}
low, high = (rollouts(TIME_STEPS[0], friction)[0] for friction in FRICTION_ENDS)
result["friction_ends_against_each_other"] = compare(low, high) | {"frictions": FRICTION_ENDS}
print(json.dumps(result, indent=2))
atomic_write(
    Path(__file__).with_name("model_time_step_probe.json"),
    lambda file: json.dump(result, file, indent=2),
)
