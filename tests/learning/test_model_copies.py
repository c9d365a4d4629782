"""Model copies in plants of a few: each copy lands in its plant and moves as it does in one
plant of all (to the solver's tolerance), a plant that blew up gives NaN for its copies
only until they are set again, and bad arguments are clear errors."""

from dataclasses import replace

import numpy as np
import pytest

from drake_dex.learning.inhand_env import InHandEnv, InHandEnvConfig
from drake_dex.learning.model_copies import ModelCopies

CONFIG = InHandEnvConfig(
    object="cuboid", grasps="models/grasps/cuboid_fingertips.npz", num_copies=5, max_goals=1
)


@pytest.fixture(scope="module")
def one_plant() -> InHandEnv:
    """Five copies in one plant, each with its own drawn mass, gains, friction and stiffness."""
    env = InHandEnv(CONFIG)
    env.reset(seed=0)
    return env


def test_copies_in_plants_of_two_move_as_in_one_plant(one_plant):
    model = ModelCopies(CONFIG, copies_per_plant=2)
    assert model.num_plants == 3 and model.num_envs == 5  # 2 + 2 + 1
    model.reset(seed=1)
    states = [one_plant.copy_state(j) for j in range(5)]
    assert len({s.friction for s in states}) == 5  # the copies are told apart
    for j, state in enumerate(states):
        model.set_copy_state(j, state)
    for j, state in enumerate(states):  # each copy in its plant, with its physics
        copied = model.copy_state(j)
        assert copied.friction == state.friction and copied.mass == state.mass
        assert copied.contact_stiffness == state.contact_stiffness
        assert np.allclose(copied.X_HO, state.X_HO, atol=1e-9)
    assert np.array_equal(model.joint_targets(), one_plant.joint_targets())

    targets = one_plant.joint_targets() + np.linspace(-0.05, 0.05, 12)
    for _ in range(4):
        expected = one_plant.simulate(targets, one_plant.config.policy_period)
        X_HO = model.simulate(targets, model.config.policy_period)
    assert np.linalg.norm(expected[:, :3, 3] - [s.X_HO[:3, 3] for s in states], axis=1).min() > 1e-4
    assert np.allclose(X_HO, expected, atol=1e-4)
    q, X_HO_now, V_HO = model.plant_state()
    q_expected, _, V_expected = one_plant.plant_state()
    assert np.allclose(X_HO_now, X_HO) and np.allclose(q, q_expected, atol=1e-4)
    assert np.allclose(V_HO, V_expected, atol=1e-2)


def test_a_plant_that_blew_up_gives_nan_for_its_copies_until_they_are_set_again(
    one_plant, monkeypatch
):
    # A plant holding a copy of 1,000 kg stands for one whose state became non-finite:
    # `InHandEnv.simulate` then gives NaN for every copy of that plant.
    simulate = InHandEnv.simulate

    def blows_up_with_a_heavy_copy(env, q_desired, duration):
        X_HO = simulate(env, q_desired, duration)
        heavy = any(env.copy_state(i).mass > 100 for i in range(env.num_envs))
        return np.full_like(X_HO, np.nan) if heavy else X_HO

    monkeypatch.setattr(InHandEnv, "simulate", blows_up_with_a_heavy_copy)
    model = ModelCopies(CONFIG, copies_per_plant=2)
    states = [one_plant.copy_state(j) for j in range(5)]
    for j, state in enumerate(states):
        model.set_copy_state(j, state)
    model.set_copy_state(3, replace(states[3], mass=1000.0))  # plant 1: copies 2 and 3
    targets = one_plant.joint_targets()
    X_HO = model.simulate(targets, 0.05)
    blown = np.isnan(X_HO).any(axis=(1, 2))
    assert blown.tolist() == [False, False, True, True, False]
    q, X_HO, V_HO = model.plant_state()
    assert np.isnan(q[2:4]).all() and np.isnan(X_HO[2:4]).all() and np.isnan(V_HO[2:4]).all()
    assert np.isfinite(q[[0, 1, 4]]).all() and np.isfinite(X_HO[[0, 1, 4]]).all()

    model.set_copy_state(3, states[3])  # copy 2 is not set again: it stays NaN
    X_HO = model.simulate(targets, 0.05)
    assert np.isnan(X_HO).any(axis=(1, 2)).tolist() == [False, False, True, False, False]
    model.set_copy_state(2, states[2])
    assert np.isfinite(model.simulate(targets, 0.05)).all()


def test_stepping_the_first_copies_steps_only_the_plants_that_hold_them(one_plant):
    model = ModelCopies(CONFIG, copies_per_plant=2)  # plants: copies 0-1, 2-3, 4
    states = [one_plant.copy_state(j) for j in range(5)]
    for j, state in enumerate(states):
        model.set_copy_state(j, state)
    targets = one_plant.joint_targets() + np.linspace(-0.05, 0.05, 12)
    X_HO = model.simulate(targets[:3], 0.05, copies=3)
    assert X_HO.shape == (3, 4, 4)
    _, X_HO_now, _ = model.plant_state()
    assert np.allclose(X_HO_now[:3], X_HO)
    # Copy 3 shares copy 2's plant: it moved, holding its own targets; copy 4's plant did not.
    assert np.array_equal(model.joint_targets()[3], one_plant.joint_targets()[3])
    assert not np.allclose(X_HO_now[3], states[3].X_HO, atol=1e-6)
    assert np.allclose(X_HO_now[4], states[4].X_HO, atol=1e-9)
    everything = ModelCopies(CONFIG, copies_per_plant=2)
    for j, state in enumerate(states):
        everything.set_copy_state(j, state)
    all_targets = np.vstack([targets[:3], one_plant.joint_targets()[3:]])
    assert np.array_equal(everything.simulate(all_targets, 0.05)[:3], X_HO)  # plants independent


def test_bad_arguments_are_named(one_plant):
    with pytest.raises(ValueError, match="copies_per_plant=0"):
        ModelCopies(CONFIG, copies_per_plant=0)
    model = ModelCopies(replace(CONFIG, num_copies=2), copies_per_plant=2)
    with pytest.raises(ValueError, match=r"q_desired must have shape \(2, 12\)"):
        model.simulate(np.zeros((3, 12)), 0.05)
    with pytest.raises(ValueError, match=r"copies=3 must be in 1..2"):
        model.simulate(np.zeros((3, 12)), 0.05, copies=3)
    with pytest.raises(IndexError, match="copy 2 is not one of the 2 model copies"):
        model.copy_state(2)
