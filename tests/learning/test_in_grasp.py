"""The scripted in-grasp rotation baseline turns the object toward the goal."""

import numpy as np
from scipy.spatial.transform import Rotation

from drake_dex.assets import models_dir
from drake_dex.learning.in_grasp import InGraspRotation
from drake_dex.learning.inhand_env import InHandEnv, InHandEnvConfig
from drake_dex.observation import NUM_JOINTS
from drake_dex.planning.grasp import load_grasps


def test_fingertips_turn_the_object_toward_the_goal_more_than_holding_still():
    path = models_dir() / "grasps" / "cuboid_fingertips.npz"
    config = InHandEnvConfig(num_copies=4, seed=0, time_step=1 / 60, grasps=str(path))
    env = InHandEnv(config)
    grasps = load_grasps(path, stable_only=True)
    # Goals 0.5 rad from each grasp's orientation, about the hand's x, y and z axes.
    trials = []
    for g, axis in zip((0, 1, 2, 3), np.eye(3)[[0, 1, 2, 0]], strict=True):
        R_HO = grasps[g].X_OH.inverse().rotation().matrix()
        trials.append((g, Rotation.from_rotvec(0.5 * axis).as_matrix() @ R_HO))
    distance = {}
    for name, policy in (("hold", None), ("in-grasp", InGraspRotation(env))):
        env.set_coupling(0.0)
        env.set_trials(trials)
        batch = env.reset(0)
        for _ in range(8):
            batch = env.step(np.zeros((4, 12)) if policy is None else policy(batch.policy_obs))
        assert batch.info["drop"].sum() == 0
        distance[name] = batch.info["info/goal_distance"]
    # The grasps sag at first under gravity, away from these goals; the scripted rotation
    # ends closer to the goal than holding still on every grasp.
    gain = distance["hold"] - distance["in-grasp"]
    assert np.all(gain > 0.05) and gain.mean() > 0.1, distance


def test_on_the_estimate_it_reads_what_the_policy_sees():
    import pytest

    from drake_dex.learning.in_grasp import InGraspConfig

    path = models_dir() / "grasps" / "cuboid_fingertips.npz"
    config = InHandEnvConfig(num_copies=2, seed=0, time_step=1 / 60, grasps=str(path))
    config.randomization.initial_pose_noise = [0.0, 0.0]  # the estimate starts at the truth
    env = InHandEnv(config)
    env.set_coupling(0.0)
    batch = env.reset(0)
    true_pose = InGraspRotation(env)
    on_estimate = InGraspRotation(env, InGraspConfig(pose_source="estimate"))
    np.testing.assert_allclose(on_estimate(batch.policy_obs), true_pose(batch.policy_obs))
    X_HO_hat, _, p_start = env.estimated_state()
    X_HO, _, p_true_start = env.privileged_state()
    np.testing.assert_allclose(p_start, p_true_start)
    np.testing.assert_allclose(X_HO_hat, X_HO, atol=1e-9)
    # A wrong estimate changes its actions, and not the privileged teacher's.
    env._pose_hat[:, :3] += 0.01
    assert not np.allclose(on_estimate(batch.policy_obs), true_pose(batch.policy_obs))
    with pytest.raises(ValueError, match="pose_source"):
        InGraspConfig(pose_source="vision")
    # Within hold_angle of the goal it holds its targets; copy 1 is far from its goal.
    R_HG_0 = env._R_HG[0].copy()
    env._R_HG[0] = X_HO[0, :3, :3]
    pushing = true_pose(batch.policy_obs)  # no hold: the pull to the start goes on
    held = InGraspRotation(env, InGraspConfig(hold_angle=0.2))(batch.policy_obs)
    assert np.all(held[0] == 0.0) and np.any(pushing[0] != 0.0)
    np.testing.assert_allclose(held[1], pushing[1])
    env._R_HG[0] = R_HG_0
    with pytest.raises(ValueError, match="hold_angle=4.0"):
        InGraspConfig(hold_angle=4.0)


def test_squeeze_gain_returns_each_joints_squeeze_to_the_grasps():
    import pytest

    from drake_dex.learning.in_grasp import InGraspConfig

    path = models_dir() / "grasps" / "cuboid_fingertips.npz"
    config = InHandEnvConfig(num_copies=2, seed=0, time_step=1 / 60, grasps=str(path))
    env = InHandEnv(config)
    env.set_coupling(0.0)
    batch = env.reset(0)
    squeeze, grasp_squeeze = env.squeeze_state()
    # At the reset the targets are the grasp's: the measured squeeze is the grasp's (noise).
    np.testing.assert_allclose(squeeze, grasp_squeeze, atol=0.02)
    assert np.abs(grasp_squeeze).max() > 0.05  # targets beyond contact
    # A joint whose target ran 0.1 rad ahead is pulled back at squeeze_gain x 0.1 rad/s;
    # within hold_angle of the goal that is the whole action.
    X_HO, _, _ = env.privileged_state()
    env._R_HG[:] = X_HO[:, :3, :3]
    env._z[0, -1, NUM_JOINTS + 4] += 0.1
    gain = 2.0
    regulated = InGraspRotation(env, InGraspConfig(hold_angle=0.2, squeeze_gain=gain))
    free = InGraspRotation(env, InGraspConfig(hold_angle=0.2))
    difference = regulated(batch.policy_obs) - free(batch.policy_obs)
    expected = -gain * (env.squeeze_state()[0] - grasp_squeeze) * config.policy_period
    np.testing.assert_allclose(difference, expected / config.action_scale, atol=1e-12)
    assert difference[0, 4] < -0.15 and np.abs(difference[1]).max() < 0.05
    with pytest.raises(ValueError, match="squeeze_gain=-1"):
        InGraspConfig(squeeze_gain=-1.0)
