"""The sampling planner and the env state it copies: a copied state goes on as the original
does, a rollout's terminal cost is the distance where the same actions leave the object,
the planner turns the object to a goal that holding still misses, and bad settings are
clear errors."""

import numpy as np
import pytest
from test_reach_following import make_env, succeeds_within_a_second

from drake_dex.geometry import rotation_distance
from drake_dex.learning.inhand_env import InHandEnv, InHandEnvConfig, RandomizationConfig
from drake_dex.learning.predictive_sampling import PredictiveSampling, PredictiveSamplingConfig

GRASPS = "models/grasps/cuboid_fingertips.npz"


def middle_contact_env(num_copies: int) -> InHandEnv:
    """An env, reset, whose every copy has the friction and contact stiffness at the middle
    of the default ranges: those of the planner's model, and the same in every copy (the
    copied state leaves them out). Mass and gains are still drawn per copy."""
    fixed = RandomizationConfig(friction=[0.9, 0.9], contact_stiffness_scale=[1.0, 1.0])
    config = InHandEnvConfig(
        object="cuboid", grasps=GRASPS, num_copies=num_copies, max_goals=1, randomization=fixed
    )
    env = InHandEnv(config)
    env.reset(seed=0)
    return env


def test_a_copied_state_goes_on_as_the_original():
    # The object's mass and the gains are drawn per copy; the copy takes them with the state.
    env = middle_contact_env(2)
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


def test_the_terminal_cost_is_the_distance_where_the_actions_leave_the_object():
    # The env's contacts are the planner model's, so the model's rollouts and the env's own
    # replay of them agree.
    env = middle_contact_env(1)
    config = env.config
    terminal = PredictiveSamplingConfig(
        samples=3, horizon=2, position_cost=0.0, drop_cost=0.0, terminal_cost=True
    )
    with pytest.raises(ValueError, match=r"copies=\[1\] must be among the env's 1 copies"):
        PredictiveSampling(env, terminal, copies=[1])
    planner = PredictiveSampling(env, terminal)
    state = env.copy_state(0)
    _, R_HG, p_HO_start = env.privileged_state()
    sequences = np.random.default_rng(0).uniform(-1, 1, (3, 2, 12))
    costs = planner._rollout_costs(state, sequences, R_HG[0], p_HO_start[0])
    distances = np.zeros((3, 2))  # (sequence, step)
    for i, sequence in enumerate(sequences):  # replayed one at a time in the env
        env.set_copy_state(0, state)
        for h, action in enumerate(sequence):
            q_desired = env.joint_targets() + config.action_scale * action
            X_HO = env.simulate(q_desired, config.policy_period)
            distances[i, h] = rotation_distance(X_HO[0, :3, :3], R_HG[0])
    # The costs are the ends, which are not the means over the steps.
    assert np.abs(distances.mean(axis=1) - distances[:, -1]).max() > 0.01
    assert np.allclose(costs, distances[:, -1], atol=1e-3)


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
