"""The ECRL pose estimator: pose errors, step conventions, fitting, coupling schedule."""

from collections.abc import Iterator

import numpy as np
import pytest
import torch
from pydrake.common.yaml import yaml_load_typed
from scipy.spatial.transform import Rotation

from drake_dex.learning.estimator import (
    EstimatorConfig,
    PoseEstimator,
    PoseSequences,
    coupling_rho,
    fit_sequences,
    make_optimizer,
    pose_errors,
    unroll,
)


@pytest.fixture(autouse=True)
def one_torch_thread() -> Iterator[None]:
    """Small recurrent nets run many tiny ops; more threads only add contention."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def small_config(**overrides: object) -> EstimatorConfig:
    """Joint data 8, shape encoding 4, 64-wide layers: fits on CPU in seconds.

    position_scale 0.1 m matches the synthetic motion below, whose position steps are a tenth
    of its rotation steps, so both errors weigh alike.
    """
    config = EstimatorConfig(
        num_joints=4,
        joint_data_dim=8,
        shape_dim=4,
        max_position_step=0.1,
        max_rotation_step=1.0,
        joint_error_scale=1.0,
        encoder_hidden_sizes=[64, 64],
        transition_hidden_sizes=[64, 64],
        sigma_hidden_sizes=[32],
        learning_rate=2e-3,
        minibatch_size=128,
        bptt_length=8,
        position_scale=0.1,
    )
    for name, value in overrides.items():
        setattr(config, name, value)
    return config


def pose_vector(position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """[p, R[:, 0], R[:, 1]] for batches (..., 3) and (..., 3, 3)."""
    return np.concatenate([position, rotation[..., 0], rotation[..., 1]], axis=-1)


def exp_so3(rotation_vectors: np.ndarray) -> np.ndarray:
    """Exp map (..., 3) -> (..., 3, 3) by scipy, a reference independent of the estimator."""
    matrices = Rotation.from_rotvec(rotation_vectors.reshape(-1, 3)).as_matrix()
    return matrices.reshape(*rotation_vectors.shape[:-1], 3, 3)


def synthetic_sequences(num_sequences: int, num_steps: int, seed: int) -> PoseSequences:
    """The object moves by a fixed linear function of the joint data z at each step.

    p_t = p_{t-1} + 0.01 A z_t and R_t = Exp(0.1 B z_t) R_{t-1} (increment in the hand frame),
    with z_t ~ N(0, I_8) and A, B fixed; the shape encoding is noise the estimator must ignore.
    Without using z, the error grows like a random walk: about 0.01 |A z| sqrt(t) in position.
    """
    fixed = np.random.default_rng(1000)
    a_matrix, b_matrix = fixed.normal(0, 0.5, (3, 8)), fixed.normal(0, 0.5, (3, 8))
    rng = np.random.default_rng(seed)
    z = rng.normal(size=(num_sequences, num_steps, 8))
    position = rng.normal(0, 0.02, (num_sequences, 3))
    rotation = exp_so3(rng.normal(0, 1.0, (num_sequences, 3)))
    true_pose = np.zeros((num_sequences, num_steps + 1, 9))
    true_pose[:, 0] = pose_vector(position, rotation)
    for t in range(num_steps):
        position = position + 0.01 * z[:, t] @ a_matrix.T
        rotation = exp_so3(0.1 * z[:, t] @ b_matrix.T) @ rotation
        true_pose[:, t + 1] = pose_vector(position, rotation)
    # The env's estimate before each step, as if it had been exact (only read at restarts).
    return PoseSequences(
        z=z.astype(np.float32),
        # Noise of the size of real encodings (a position_scale), unit-sized once scaled.
        shape=(0.1 * rng.normal(size=(num_sequences, num_steps, 4))).astype(np.float32),
        true_pose=true_pose[:, 1:].astype(np.float32),
        pose_before=true_pose[:, :-1].astype(np.float32),
    )


def run(estimator: PoseEstimator, data: PoseSequences) -> tuple[torch.Tensor, torch.Tensor]:
    """Poses and sigmas of the estimator left to itself from the first recorded state."""
    num_sequences, num_steps = data.z.shape[:2]
    with torch.no_grad():
        poses, sigmas, _ = unroll(
            estimator,
            torch.from_numpy(data.z),
            torch.from_numpy(data.shape),
            torch.from_numpy(data.pose_before),
            torch.zeros(num_sequences, num_steps, estimator.config.latent_dim),
            torch.zeros(num_sequences, num_steps, dtype=torch.bool),
        )
    return poses, sigmas


def test_pose_errors_match_known_rotation() -> None:
    # A rotation of 0.3 rad about z and a 5 cm offset: the errors are exactly those.
    identity = torch.tensor([[0.0, 0.0, 0.0, 1, 0, 0, 0, 1, 0]])
    rotation = exp_so3(np.array([[0.0, 0.0, 0.3]]))
    moved = torch.from_numpy(pose_vector(np.array([[0.0, 0.05, 0.0]]), rotation)).float()
    position_error, rotation_error = pose_errors(moved, identity)
    assert position_error.item() == pytest.approx(0.05, rel=1e-6)
    assert rotation_error.item() == pytest.approx(0.3, rel=1e-5)


def test_step_applies_the_transition_increment_in_the_hand_frame() -> None:
    # With the transition's last layer set to output a fixed increment (through the bounding
    # tanh), one step must move the pose by exactly that increment: p + dp, Exp(dw) R.
    config = small_config()
    estimator = PoseEstimator(config, generator=torch.Generator().manual_seed(0))
    increment = torch.zeros(config.latent_dim + 6)
    bounds = torch.tensor([config.max_position_step] * 3 + [config.max_rotation_step] * 3)
    wanted = torch.tensor([0.01, -0.02, 0.03, 0.2, -0.1, 0.4])
    increment[config.latent_dim :] = torch.atanh(wanted / bounds)
    output_layer = estimator.transition.layers[-1]
    with torch.no_grad():
        output_layer.weight.zero_()
        output_layer.bias.copy_(increment)
    rotation = exp_so3(np.array([[0.5, 0.2, -0.3]]))
    pose = pose_vector(np.array([[0.1, 0.0, 0.2]]), rotation).astype(np.float32)
    state = np.zeros((1, config.latent_dim), dtype=np.float32)
    z, shape = np.ones((1, 8), np.float32), np.ones((1, 4), np.float32)
    new_state, new_pose, sigma = estimator.step_numpy(state, z, shape, pose)
    expected_rotation = exp_so3(np.array([[0.2, -0.1, 0.4]])) @ rotation
    expected = pose_vector(np.array([[0.11, -0.02, 0.23]]), expected_rotation)
    np.testing.assert_allclose(new_pose, expected, atol=1e-6)
    assert new_pose.dtype == np.float32 and new_state.shape == (1, config.latent_dim)
    assert sigma.shape == (1, 2) and np.all(sigma > 0)


def test_restart_takes_the_recorded_state() -> None:
    config = small_config()
    estimator = PoseEstimator(config, generator=torch.Generator().manual_seed(0))
    data = synthetic_sequences(num_sequences=4, num_steps=5, seed=0)
    z, shape, pose_before = (torch.from_numpy(x) for x in (data.z, data.shape, data.pose_before))
    # Zero latents before step 0 (as `run` assumes), arbitrary recorded ones after.
    state_before = torch.rand(4, 5, config.latent_dim, generator=torch.Generator().manual_seed(1))
    state_before[:, 0] = 0.0
    restart = torch.zeros(4, 5, dtype=torch.bool)
    restart[1, 2] = True
    with torch.no_grad():
        poses, _, _ = unroll(estimator, z, shape, pose_before, state_before, restart)
        _, restarted_pose, _ = estimator.step(
            state_before[1:2, 2], z[1:2, 2], shape[1:2, 2], pose_before[1:2, 2]
        )
    running_poses, _ = run(estimator, data)
    # Env 1 restarts before step 2 from the recorded (latent, pose); env 0 runs on its own.
    torch.testing.assert_close(poses[1, 2], restarted_pose[0])
    assert not torch.allclose(poses[1, 2], running_poses[1, 2])
    torch.testing.assert_close(poses[0], running_poses[0])


def test_sequences_from_rollout_info() -> None:
    # A rollout of T = 3 steps over N = 2 envs; env 1's episode ends at step 0.
    rng = np.random.default_rng(0)
    info = {
        "estimator/z": rng.normal(size=(3, 2, 8)),
        "estimator/shape": rng.normal(size=(3, 2, 4)),
        "estimator/true_pose": rng.normal(size=(3, 2, 9)),
        "estimator/pose_before": rng.normal(size=(3, 2, 9)),
    }
    done = np.array([[False, True], [False, False], [False, False]])
    sequences = PoseSequences.from_rollout(info, done)
    sequences.check(small_config())
    np.testing.assert_allclose(sequences.z[1, 2], info["estimator/z"][2, 1], rtol=1e-6)
    assert sequences.restart.tolist() == [[False, False, False], [False, True, False]]
    assert sequences.state_before is None


def test_fit_sequences_learns_a_known_motion_model() -> None:
    config = small_config(num_epochs=32)
    estimator = PoseEstimator(config, generator=torch.Generator().manual_seed(0))
    optimizer = make_optimizer(estimator)
    train_data = synthetic_sequences(num_sequences=512, num_steps=8, seed=1)
    stats = fit_sequences(estimator, optimizer, train_data, np.random.default_rng(0))
    assert set(stats) >= {"estimator/position_error", "estimator/sigma_nll"}

    test_data = synthetic_sequences(num_sequences=128, num_steps=8, seed=2)
    true_pose = torch.from_numpy(test_data.true_pose)
    poses, sigmas = run(estimator, test_data)
    position_error, rotation_error = pose_errors(poses, true_pose)
    # Baseline: the estimate that never leaves the initial pose drifts like the random walk.
    still = torch.from_numpy(test_data.pose_before[:, :1]).expand_as(true_pose)
    still_position_error, still_rotation_error = pose_errors(still, true_pose)
    assert position_error.mean() < 0.3 * still_position_error.mean()
    assert rotation_error.mean() < 0.2 * still_rotation_error.mean()
    # The Gaussian NLL makes sigma the RMS error it should expect (within a factor of 2).
    position_ratio = sigmas[..., 0].mean() / position_error.square().mean().sqrt()
    rotation_ratio = sigmas[..., 1].mean() / rotation_error.square().mean().sqrt()
    assert 0.5 < position_ratio < 2.0 and 0.5 < rotation_ratio < 2.0


def test_coupling_schedule() -> None:
    # rho_0 = 1 falls by 5e-4 per iteration: 0.5 after 1000 iterations, 0 from 2000 on.
    assert coupling_rho(0) == 1.0
    assert coupling_rho(1000) == pytest.approx(0.5)
    assert coupling_rho(2000) == 0.0 and coupling_rho(5000) == 0.0
    assert coupling_rho(10, rho_0=0.5, delta_rho=0.01) == pytest.approx(0.4)


def test_bad_config_and_data_raise_value_error() -> None:
    with pytest.raises(ValueError, match=r"learning_rate must be positive; got -1\.0"):
        PoseEstimator(small_config(learning_rate=-1.0))
    config = yaml_load_typed(schema=EstimatorConfig, data="latent_dim: 16\n")
    assert config.latent_dim == 16 and config.joint_data_dim == 144
    estimator = PoseEstimator(small_config())
    data = synthetic_sequences(num_sequences=4, num_steps=3, seed=0)
    data.shape = data.shape[..., :3]
    with pytest.raises(ValueError, match=r"PoseSequences.shape has shape \(4, 3, 3\)"):
        fit_sequences(estimator, make_optimizer(estimator), data, np.random.default_rng(0))
