"""Stopping when the estimate reaches the goal: the distance is read from the observation,
a stopped agent is exactly a hand holding its targets, and bad angles are named."""

import numpy as np
import pytest

from drake_dex.geometry import rotations_at_angles, to_6d, uniform_rotations
from drake_dex.learning.agent import InHandAgent, StopAtGoal, estimated_goal_distance
from drake_dex.learning.evaluation import TrialRunOptions, run_trials_parallel
from drake_dex.observation import POLICY_OBS_DIM, SLICES
from drake_dex.planning.grasp import load_grasps


def observations_at(angles: np.ndarray, seed: int = 0) -> np.ndarray:
    """Random observations whose goal slot R_OG is a rotation by `angles` [rad]."""
    rng = np.random.default_rng(seed)
    obs = rng.normal(size=(len(angles), POLICY_OBS_DIM))
    R_OG = rotations_at_angles(rng, np.tile(np.eye(3), (len(angles), 1, 1)), angles)
    obs[:, SLICES.goal] = to_6d(R_OG)
    return obs


def test_the_stop_holds_exactly_the_rows_whose_estimate_is_at_the_goal():
    angles = np.array([0.05, 0.25, 0.35, 1.0, 2.5])
    obs = observations_at(angles)
    np.testing.assert_allclose(estimated_goal_distance(obs), angles, atol=1e-9)
    moving = np.arange(5 * 12, dtype=float).reshape(5, 12) + 1.0
    actions = StopAtGoal(lambda o: moving[: len(o)], stop_angle=0.3)(obs)
    np.testing.assert_array_equal(actions[:2], 0.0)
    np.testing.assert_array_equal(actions[2:], moving[2:])


def test_an_agent_stopped_everywhere_is_the_hand_holding_still(tiny_agent):
    agent = InHandAgent.load(tiny_agent)
    grasps = load_grasps(agent.config.env.grasp_path(), stable_only=True)
    rng = np.random.default_rng(1)
    goals = uniform_rotations(rng, 4)
    scripted = [(int(g), R) for g, R in zip(rng.integers(len(grasps), size=4), goals, strict=True)]
    options = TrialRunOptions(num_copies=2, chunk_size=2, workers=1, progress=False)
    held = run_trials_parallel(agent, "cuboid", scripted, 0, options, policy="hold-still")
    stopped = run_trials_parallel(agent, "cuboid", scripted, 0, options, stop_angle=np.pi - 1e-9)
    moving = run_trials_parallel(agent, "cuboid", scripted, 0, options)
    for key in ("success", "drop", "R_HO", "return_dense"):
        np.testing.assert_array_equal(stopped[key], held[key])
    assert not np.array_equal(moving["R_HO"], held["R_HO"])


def test_bad_stop_angles_are_named(tiny_agent):
    with pytest.raises(ValueError, match="stop_angle=-0.1 must lie in"):
        StopAtGoal(lambda o: o, -0.1)
    agent = InHandAgent.load(tiny_agent)
    with pytest.raises(ValueError, match="'hold-still' policy has none"):
        run_trials_parallel(
            agent, "cuboid", [(0, np.eye(3))], 0, policy="hold-still", stop_angle=0.2
        )
    with pytest.raises(ValueError, match="stop_angle=4.0"):
        run_trials_parallel(agent, "cuboid", [(0, np.eye(3))], 0, stop_angle=4.0)
