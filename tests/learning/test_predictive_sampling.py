"""The sampling planner and the env state it copies: a copied state goes on as the original
does, the planner turns the object to a goal that holding still misses, and bad settings
are clear errors."""

import numpy as np
import pytest
from test_reach_following import make_env, succeeds_within_a_second

from drake_dex.learning.inhand_env import InHandEnv, InHandEnvConfig, RandomizationConfig
from drake_dex.learning.predictive_sampling import PredictiveSampling, PredictiveSamplingConfig

GRASPS = "models/grasps/cuboid_fingertips.npz"


def test_a_copied_state_goes_on_as_the_original():
    # Same friction and stiffness in every copy (the state leaves them out); the object's
    # mass and the gains are drawn per copy, and the copy takes them with the state.
    fixed = RandomizationConfig(friction=[0.9, 0.9], contact_stiffness_scale=[1.0, 1.0])
    config = InHandEnvConfig(
        object="cuboid", grasps=GRASPS, num_copies=2, max_goals=1, randomization=fixed
    )
    env = InHandEnv(config)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(3):  # moving: velocities and targets away from the grasp's
        env.step(rng.uniform(-1, 1, (2, 12)))
    state = env.copy_state(0)
    assert np.linalg.norm(state.hand_v) > 0.01
    env.set_copy_state(1, state)
    assert np.allclose(env.copy_state(1).X_HO, state.X_HO, atol=1e-9)
    X_HO = env.simulate(np.tile(state.q_desired + 0.02, (2, 1)), 0.2)
    assert np.linalg.norm(X_HO[0, :3, 3] - state.X_HO[:3, 3]) > 1e-4  # it did move
    assert np.allclose(X_HO[1], X_HO[0], atol=1e-5)


@pytest.mark.parametrize("policy", ["predictive-sampling", "hold-still"])
def test_the_planner_turns_the_object_to_a_goal_that_holding_still_misses(policy):
    # 0.9 rad about the cuboid's long axis: the planner gets there within a second; holding
    # still settles about 0.74 rad away.
    env = make_env([0.0, 0.0, -0.9])
    planner = PredictiveSampling(env) if policy == "predictive-sampling" else None
    assert succeeds_within_a_second(env, planner) == (policy == "predictive-sampling")


def test_bad_planner_settings_are_named():
    with pytest.raises(ValueError, match=r"PredictiveSamplingConfig.samples=2"):
        PredictiveSamplingConfig(samples=2)
    with pytest.raises(ValueError, match=r"PredictiveSamplingConfig.horizon=0"):
        PredictiveSamplingConfig(horizon=0)
    with pytest.raises(ValueError, match=r"PredictiveSamplingConfig.noise=-0.1"):
        PredictiveSamplingConfig(noise=-0.1)
