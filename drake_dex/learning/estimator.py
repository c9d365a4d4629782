"""The ECRL recurrent tactile pose estimator, its supervised training, and the coupling schedule.

The estimator (Röstel et al. 2023, "ECRL"; architecture of Pitz et al. 2024, REFERENCE
section 4) updates the estimated object pose in the hand frame H once per policy step:

    e       = encoder([q, (q_d - q) / error_scale])             z: 6 samples of [q, q_d] (144)
    out     = transition([e, h, S / L, p / L, R[:, :2]])        S: shape encoding (192), L =
                                                                position_scale
    h'      = tanh(out[:latent])                                recurrent latent
    p'      = p + dp_max tanh(out[latent : latent + 3])         position increment, in H
    R'      = Exp(dR_max tanh(out[latent + 3 : latent + 6])) R  rotation increment: axis-angle
                                                                (rad) in H, applied on the left
    sigma   = (position_scale, 1) * exp(sigma_net(h'))          (position [m], rotation [rad])

The increments are bounded (dp_max = max_position_step, dR_max = max_rotation_step per policy
step, well above what a held object does in 50 ms) and the inputs scaled to about unit size.
Without both, the first Adam steps made increments of tenths of a radian per step, the
recurrence drifted to random orientations (mean error 2 rad, worse than never updating) and
the geodesic loss, flat near pi, could not bring it back (measured on the 643k-step run).

A pose is 9 numbers: position (3) then the first two columns of R (6-D rotation, Zhou et al.
2019), i.e. `[p, R[:, 0], R[:, 1]]`; input rotations are re-orthonormalised by Gram-Schmidt.
The latent passes through tanh so that a long recurrence cannot blow up.

Training (`fit_sequences`) is truncated back-propagation through time on sequences of
(z, S, true pose). The shape encoding is the one the environment computed from its estimate
at each step and is taken as given. Losses, per predicted step:
    position_loss = |p' - p_true|^2 / position_scale^2
    rotation_loss = angle(R', R_true)^2                         geodesic angle [rad]
    sigma_nll     = Gaussian NLL of the error magnitudes e under sigma,
                    e^2 / (2 sigma^2) + log sigma for each of position and rotation,
so the pose is fitted directly and sigma learns the RMS error it should expect. The NLL sees
the errors and the latent detached: a large predicted sigma cannot down-weight the pose loss,
and the uncertainty head cannot pull the latent away from what the pose needs.

In the environment, each env keeps (latent, estimate): zeros and the known initial pose at an
episode start. After each physics step it writes into `info` the estimator's inputs
"estimator/z", "estimator/shape", "estimator/pose_before", "estimator/state_before" and the
target "estimator/true_pose", then updates its estimate with `step_numpy`. A training callback
turns a rollout into sequences with `PoseSequences.from_rollout`, fits them, and sends the new
weights to the envs.

ECRL coupling (`coupling_rho`): rho is the probability that an environment's policy observes the
TRUE object pose (and the shape encoding computed from it) instead of the estimator's. We read
it as drawn once per environment at every episode start, so an episode is either fully coupled
to the estimator or not. rho starts at rho_0 = 1 and falls by delta_rho = 5e-4 per PPO
iteration to 0, after which the policy only ever sees estimates, as at deployment.
"""

import math
from collections import defaultdict
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Self

import numpy as np
import torch
from torch import nn

from drake_dex.learning.networks import MLP

__all__ = [
    "FIT_STAT_NAMES",
    "POSE_DIM",
    "EstimatorConfig",
    "PoseEstimator",
    "PoseSequences",
    "coupling_rho",
    "fit_sequences",
    "make_optimizer",
    "pose_errors",
    "unroll",
]

FIT_STAT_NAMES = (
    "estimator/loss",
    "estimator/position_loss",
    "estimator/rotation_loss",
    "estimator/sigma_nll",
    "estimator/position_error",
    "estimator/rotation_error",
    "estimator/sigma_position",
    "estimator/sigma_rotation",
)
"""What `fit_sequences` returns, in this order."""

POSE_DIM = 9
"""Position (3) + first two columns of the rotation matrix (6)."""


@dataclass
class EstimatorConfig:
    """Sizes and training hyper-parameters of the pose estimator.

    Training values follow REFERENCE section 4; layer widths are shrunk for CPU (the reference
    uses 4 x 512 for encoder and transition and 4 x 256 for sigma).
    """

    num_joints: int = 12
    """Actuated joints: each sample of z is [q, q_d], 2 x num_joints numbers."""
    joint_data_dim: int = 144
    """z(t): 6 samples x (12 joint angles + 12 joint targets)."""
    shape_dim: int = 192
    """Shape encoding: vector BPS, 64 points x 3."""
    encoding_dim: int = 32
    """Output of the encoder MLP."""
    latent_dim: int = 32
    """Recurrent latent carried between steps."""
    encoder_hidden_sizes: list[int] = field(default_factory=lambda: [256, 256])
    """Encoder MLP hidden widths."""
    transition_hidden_sizes: list[int] = field(default_factory=lambda: [256, 256])
    """Transition MLP hidden widths."""
    sigma_hidden_sizes: list[int] = field(default_factory=lambda: [256, 256])
    """Sigma MLP hidden widths."""
    max_position_step: float = 0.005
    """[m] bound of the position increment per step."""
    max_rotation_step: float = 0.1
    """[rad] bound of each axis-angle component of the rotation increment per step."""
    joint_error_scale: float = 0.05
    """[rad] scale of the control errors q_d - q fed to the encoder."""
    learning_rate: float = 1e-4
    """Adam learning rate."""
    adam_beta1: float = 0.9
    """Adam beta 1."""
    adam_beta2: float = 0.99
    """Adam beta 2."""
    weight_decay: float = 1e-5
    """Adam (L2) weight decay."""
    max_grad_norm: float = 1.0
    """Gradient-norm clip."""
    minibatch_size: int = 32
    """Sequences per gradient step."""
    replay_rollouts: int = 8
    """The estimator is fitted on the sequences of this many most recent rollouts."""
    num_epochs: int = 1
    """Passes over the sequences per `fit_sequences` call."""
    bptt_length: int = 32
    """Steps per truncated-BPTT chunk; the recurrent state is detached between chunks."""
    position_scale: float = 0.05
    """Length [m] that makes position and rotation errors comparable: a rotation error of
    theta moves the surface of an object of about this radius by position_scale x theta, so the
    pose loss weighs |position error| / position_scale like theta. Also the initial sigma of
    the position (the rotation's starts at 1 rad)."""
    rho_0: float = 1.0
    """ECRL: initial probability that the policy sees the true pose."""
    delta_rho: float = 5e-4
    """ECRL: decrease of rho per PPO iteration."""

    def validate(self) -> None:
        """Raises ValueError naming the first field with an invalid value."""
        checks = [
            ("joint_data_dim", self.joint_data_dim >= 1, "at least 1"),
            ("shape_dim", self.shape_dim >= 0, "non-negative"),
            ("encoding_dim", self.encoding_dim >= 1, "at least 1"),
            ("latent_dim", self.latent_dim >= 1, "at least 1"),
            ("num_joints", self.num_joints >= 1, "at least 1"),
            (
                "joint_data_dim",
                self.joint_data_dim % (2 * self.num_joints) == 0,
                f"a multiple of 2 x num_joints = {2 * self.num_joints} (samples of q, q_d)",
            ),
            ("max_position_step", self.max_position_step > 0, "positive"),
            ("max_rotation_step", self.max_rotation_step > 0, "positive"),
            ("joint_error_scale", self.joint_error_scale > 0, "positive"),
            ("learning_rate", self.learning_rate > 0, "positive"),
            ("adam_beta1", 0 <= self.adam_beta1 < 1, "in [0, 1)"),
            ("adam_beta2", 0 <= self.adam_beta2 < 1, "in [0, 1)"),
            ("weight_decay", self.weight_decay >= 0, "non-negative"),
            ("max_grad_norm", self.max_grad_norm > 0, "positive"),
            ("minibatch_size", self.minibatch_size >= 1, "at least 1"),
            ("num_epochs", self.num_epochs >= 1, "at least 1"),
            ("replay_rollouts", self.replay_rollouts >= 1, "at least 1"),
            ("bptt_length", self.bptt_length >= 1, "at least 1"),
            ("position_scale", self.position_scale > 0, "positive"),
            ("rho_0", 0 <= self.rho_0 <= 1, "in [0, 1]"),
            ("delta_rho", self.delta_rho >= 0, "non-negative"),
        ]
        for name, valid, requirement in checks:
            if not valid:
                raise ValueError(
                    f"EstimatorConfig.{name} must be {requirement}; got {getattr(self, name)!r}"
                )


def coupling_rho(iteration: int, rho_0: float = 1.0, delta_rho: float = 5e-4) -> float:
    """ECRL coupling: probability that an env's policy sees the true pose at this iteration.

    Args:
        iteration: 0-based PPO iteration.
        rho_0: Value at iteration 0.
        delta_rho: Decrease per iteration.

    Returns:
        max(0, rho_0 - delta_rho x iteration).
    """
    return max(0.0, rho_0 - delta_rho * iteration)


def _rotation_from_6d(rotation_6d: torch.Tensor) -> torch.Tensor:
    """(..., 6) first two columns -> (..., 3, 3) rotation, by Gram-Schmidt."""
    first = nn.functional.normalize(rotation_6d[..., 0:3], dim=-1)
    second = rotation_6d[..., 3:6]
    second = nn.functional.normalize(
        second - (first * second).sum(dim=-1, keepdim=True) * first, dim=-1
    )
    third = torch.linalg.cross(first, second, dim=-1)
    return torch.stack([first, second, third], dim=-1)


def _rotation_from_axis_angle(axis_angle: torch.Tensor) -> torch.Tensor:
    """(..., 3) rotation vector -> (..., 3, 3), Rodrigues' formula with a small-angle series."""
    angle_squared = (axis_angle**2).sum(dim=-1, keepdim=True).unsqueeze(-1)
    small = angle_squared < 1e-8
    angle = torch.sqrt(torch.where(small, torch.ones_like(angle_squared), angle_squared))
    sin_term = torch.where(small, 1.0 - angle_squared / 6.0, torch.sin(angle) / angle)
    cos_term = torch.where(small, 0.5 - angle_squared / 24.0, (1.0 - torch.cos(angle)) / angle**2)
    x, y, z = axis_angle.unbind(dim=-1)
    zero = torch.zeros_like(x)
    skew = torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], dim=-1)
    skew = skew.reshape(*axis_angle.shape[:-1], 3, 3)
    identity = torch.eye(3, dtype=axis_angle.dtype).expand_as(skew)
    return identity + sin_term * skew + cos_term * (skew @ skew)


def pose_errors(
    estimated_pose: torch.Tensor, true_pose: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """Position error [m] and geodesic rotation error [rad] between (..., 9) poses.

    Args:
        estimated_pose: Estimated poses.
        true_pose: Reference poses.

    Returns:
        (position_error, rotation_error), each of shape (...).
    """
    position_error = torch.linalg.vector_norm(estimated_pose[..., :3] - true_pose[..., :3], dim=-1)
    rotation_difference = _rotation_from_6d(estimated_pose[..., 3:]) - _rotation_from_6d(
        true_pose[..., 3:]
    )
    # |R1 - R2|_F = 2 sqrt(2) sin(angle / 2); the epsilon keeps the gradient finite at zero.
    chord = torch.sqrt((rotation_difference**2).sum(dim=(-2, -1)) + 1e-12)
    rotation_error = 2.0 * torch.asin((chord / (2.0 * math.sqrt(2.0))).clamp(max=1.0 - 1e-7))
    return position_error, rotation_error


class PoseEstimator(nn.Module):
    """The recurrent estimator: `step(state, z, shape, pose) -> (state, pose, sigma)`."""

    def __init__(self, config: EstimatorConfig, generator: torch.Generator | None = None) -> None:
        """Builds encoder, transition and sigma MLPs (ELU).

        Args:
            config: Sizes (validated here).
            generator: Source of the initial weights.
        """
        super().__init__()
        config.validate()
        self.config = config
        self.encoder = MLP(
            config.joint_data_dim,
            config.encoding_dim,
            config.encoder_hidden_sizes,
            generator=generator,
        )
        transition_input = config.encoding_dim + config.latent_dim + config.shape_dim + POSE_DIM
        # A small output gain starts the estimator near "the object does not move".
        self.transition = MLP(
            transition_input,
            config.latent_dim + 6,
            config.transition_hidden_sizes,
            output_gain=0.01,
            generator=generator,
        )
        self.sigma_net = MLP(
            config.latent_dim, 2, config.sigma_hidden_sizes, output_gain=0.01, generator=generator
        )
        self.register_buffer("sigma_scale", torch.tensor([config.position_scale, 1.0]))

    def initial_state(self, batch_size: int) -> torch.Tensor:
        """The latent at an episode start: zeros (B, latent_dim)."""
        return torch.zeros(batch_size, self.config.latent_dim)

    def step(
        self, state: torch.Tensor, z: torch.Tensor, shape: torch.Tensor, pose: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """One recurrent update for a batch.

        Args:
            state: (B, latent_dim) latent.
            z: (B, joint_data_dim) stacked joint data of this step: samples of [q, q_d].
            shape: (B, shape_dim) shape encoding at the current estimate.
            pose: (B, 9) current pose estimate.

        Returns:
            (new_state (B, latent_dim), new_pose (B, 9), sigma (B, 2) = position [m], rotation
            [rad] uncertainty).
        """
        config = self.config
        latent_dim, length = config.latent_dim, config.position_scale
        samples = z.reshape(len(z), -1, 2 * config.num_joints)
        q, q_desired = samples[..., : config.num_joints], samples[..., config.num_joints :]
        joint_inputs = torch.cat([q, (q_desired - q) / config.joint_error_scale], dim=-1)
        inputs = [
            self.encoder(joint_inputs.reshape(len(z), -1)),
            state,
            shape / length,
            pose[:, :3] / length,
            pose[:, 3:],
        ]
        out = self.transition(torch.cat(inputs, dim=-1))
        new_state = torch.tanh(out[:, :latent_dim])
        position = pose[:, :3] + config.max_position_step * torch.tanh(
            out[:, latent_dim : latent_dim + 3]
        )
        rotation_step = config.max_rotation_step * torch.tanh(out[:, latent_dim + 3 :])
        rotation = _rotation_from_axis_angle(rotation_step) @ _rotation_from_6d(pose[:, 3:])
        new_pose = torch.cat([position, rotation[..., 0], rotation[..., 1]], dim=-1)
        # Detached: the uncertainty reads the latent but never reshapes it (nor the pose).
        # The clamp keeps the NLL finite; the scales start sigma at (position_scale, 1 rad).
        log_sigma = self.sigma_net(new_state.detach()).clamp(-12.0, 4.0)
        sigma = log_sigma.exp() * self.sigma_scale
        return new_state, new_pose, sigma

    @torch.no_grad()
    def step_numpy(
        self, state: np.ndarray, z: np.ndarray, shape: np.ndarray, pose: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`step` for numpy arrays (float32 out), without gradients: for use inside an env."""
        outputs = self.step(
            *(torch.as_tensor(np.asarray(x, dtype=np.float32)) for x in (state, z, shape, pose))
        )
        return tuple(output.numpy() for output in outputs)


@dataclass
class PoseSequences:
    """B training sequences of T steps (numpy arrays), as the env recorded them.

    Step t: the estimator, in state (latent, pose estimate) before step t, observes `z[:, t]`
    and `shape[:, t]` and predicts `true_pose[:, t]`. Each sequence starts from the env's
    recorded state before its first step, `(state_before[:, 0], pose_before[:, 0])`, and then
    runs on its own predictions, except that before a step where `restart` is set (the env
    re-initialised its estimator: a new episode began) it again takes the recorded state.
    So every step carries a loss, and the data match what the env's estimator saw.
    """

    z: np.ndarray
    """(B, T, joint_data_dim): stacked joint data of each step."""
    shape: np.ndarray
    """(B, T, shape_dim): shape encoding the env computed from its estimate before the step."""
    true_pose: np.ndarray
    """(B, T, 9): the object pose after the step (the target)."""
    pose_before: np.ndarray
    """(B, T, 9): the env's pose estimate before the step (at an episode start: the known
    initial pose)."""
    state_before: np.ndarray | None = None
    """(B, T, latent_dim): the env's latent before the step; None means zeros."""
    restart: np.ndarray | None = None
    """(B, T) bool: restart from the recorded state before step t; None means never after
    step 0 (which always starts from the recorded state)."""

    @classmethod
    def from_rollout(cls, info: Mapping[str, np.ndarray], done: np.ndarray) -> Self:
        """One sequence per env from a rollout's stacked info arrays (`ppo.RolloutInfo.info`).

        Reads the keys "estimator/z", "estimator/shape", "estimator/true_pose",
        "estimator/pose_before" and, if present, "estimator/state_before", each (T, N, ...),
        and restarts after every step where the episode ended.

        Args:
            info: The rollout's info arrays, stacked over the T steps.
            done: (T, N) bool, `terminated | truncated`.

        Returns:
            N sequences of T steps.
        """

        def per_env(key: str) -> np.ndarray:
            return np.swapaxes(np.asarray(info[key], dtype=np.float32), 0, 1)

        restart = np.zeros(done.T.shape, dtype=bool)
        restart[:, 1:] = done.T[:, :-1]
        return cls(
            z=per_env("estimator/z"),
            shape=per_env("estimator/shape"),
            true_pose=per_env("estimator/true_pose"),
            pose_before=per_env("estimator/pose_before"),
            state_before=(
                per_env("estimator/state_before") if "estimator/state_before" in info else None
            ),
            restart=restart,
        )

    @classmethod
    def concatenate(cls, parts: "list[PoseSequences]") -> Self:
        """All sequences of `parts` (same number of steps each) as one set."""
        if not parts:
            raise ValueError("PoseSequences.concatenate needs at least one set")
        num_steps = {part.true_pose.shape[1] for part in parts}
        if len(num_steps) != 1:
            raise ValueError(f"sequence sets have different lengths {sorted(num_steps)}")

        def joined(name: str, fill) -> np.ndarray | None:
            values = [getattr(part, name) for part in parts]
            if all(value is None for value in values):
                return None
            return np.concatenate(
                [
                    fill(part) if value is None else value
                    for part, value in zip(parts, values, strict=True)
                ]
            )

        latent_dims = [p.state_before.shape[-1] for p in parts if p.state_before is not None]

        def zeros_state(part: "PoseSequences") -> np.ndarray:
            return np.zeros((*part.true_pose.shape[:2], latent_dims[0]), np.float32)

        def no_restart(part: "PoseSequences") -> np.ndarray:
            return np.zeros(part.true_pose.shape[:2], bool)

        return cls(
            z=np.concatenate([part.z for part in parts]),
            shape=np.concatenate([part.shape for part in parts]),
            true_pose=np.concatenate([part.true_pose for part in parts]),
            pose_before=np.concatenate([part.pose_before for part in parts]),
            state_before=joined("state_before", zeros_state),
            restart=joined("restart", no_restart),
        )

    def check(self, config: EstimatorConfig) -> None:
        """Raises ValueError naming the first array with a wrong shape."""
        num_sequences, num_steps = self.true_pose.shape[:2]
        expected = {
            "z": (num_sequences, num_steps, config.joint_data_dim),
            "shape": (num_sequences, num_steps, config.shape_dim),
            "true_pose": (num_sequences, num_steps, POSE_DIM),
            "pose_before": (num_sequences, num_steps, POSE_DIM),
            "state_before": (num_sequences, num_steps, config.latent_dim),
            "restart": (num_sequences, num_steps),
        }
        for name, shape in expected.items():
            value = getattr(self, name)
            if value is not None and np.shape(value) != shape:
                raise ValueError(
                    f"PoseSequences.{name} has shape {np.shape(value)}; expected {shape}"
                )


def unroll(
    estimator: PoseEstimator,
    z: torch.Tensor,
    shape: torch.Tensor,
    pose_before: torch.Tensor,
    state_before: torch.Tensor,
    restart: torch.Tensor,
    carried: tuple[torch.Tensor, torch.Tensor] | None = None,
) -> tuple[torch.Tensor, torch.Tensor, tuple[torch.Tensor, torch.Tensor]]:
    """Runs the estimator over K steps (see `PoseSequences` for the step convention).

    Args:
        estimator: The estimator.
        z: (B, K, joint_data_dim).
        shape: (B, K, shape_dim).
        pose_before: (B, K, 9) recorded estimates, taken where the recurrence restarts.
        state_before: (B, K, latent_dim) recorded latents, taken where it restarts.
        restart: (B, K) bool; step 0 restarts too unless `carried` is given.
        carried: (latent, pose) from a previous chunk, to continue from.

    Returns:
        (poses (B, K, 9), sigmas (B, K, 2), (latent, pose) after the last step).
    """
    state, pose = carried if carried is not None else (state_before[:, 0], pose_before[:, 0])
    poses, sigmas = [], []
    for t in range(z.shape[1]):
        restart_t = restart[:, t : t + 1]
        state = torch.where(restart_t, state_before[:, t], state)
        pose = torch.where(restart_t, pose_before[:, t], pose)
        state, pose, sigma = estimator.step(state, z[:, t], shape[:, t], pose)
        poses.append(pose)
        sigmas.append(sigma)
    return torch.stack(poses, dim=1), torch.stack(sigmas, dim=1), (state, pose)


def make_optimizer(estimator: PoseEstimator) -> torch.optim.Adam:
    """Adam with the config's learning rate, betas and weight decay."""
    config = estimator.config
    return torch.optim.Adam(
        estimator.parameters(),
        lr=config.learning_rate,
        betas=(config.adam_beta1, config.adam_beta2),
        weight_decay=config.weight_decay,
    )


def fit_sequences(
    estimator: PoseEstimator,
    optimizer: torch.optim.Optimizer,
    sequences: PoseSequences,
    rng: np.random.Generator,
) -> dict[str, float]:
    """Supervised truncated-BPTT training on sequences, `config.num_epochs` passes.

    Each minibatch of sequences is unrolled in chunks of `bptt_length` steps, with one gradient
    step per chunk and the recurrent state carried, detached, into the next chunk.

    Args:
        estimator: Trained in place.
        optimizer: From `make_optimizer` (kept across calls so Adam's moments persist).
        sequences: The training data.
        rng: Shuffles the sequences.

    Returns:
        Means over all chunks, named for logging: "estimator/loss", "estimator/position_loss",
        "estimator/rotation_loss", "estimator/sigma_nll", "estimator/position_error" [m],
        "estimator/rotation_error" [rad], "estimator/sigma_position" [m],
        "estimator/sigma_rotation" [rad].
    """
    config = estimator.config
    sequences.check(config)
    num_sequences, num_steps = sequences.true_pose.shape[:2]
    z = torch.as_tensor(sequences.z, dtype=torch.float32)
    shape = torch.as_tensor(sequences.shape, dtype=torch.float32)
    true_pose = torch.as_tensor(sequences.true_pose, dtype=torch.float32)
    pose_before = torch.as_tensor(sequences.pose_before, dtype=torch.float32)
    if sequences.state_before is None:
        state_before = torch.zeros(num_sequences, num_steps, config.latent_dim)
    else:
        state_before = torch.as_tensor(sequences.state_before, dtype=torch.float32)
    if sequences.restart is None:
        restart = torch.zeros(num_sequences, num_steps, dtype=torch.bool)
    else:
        restart = torch.as_tensor(sequences.restart, dtype=torch.bool)

    stats: dict[str, list[float]] = defaultdict(list)
    for _ in range(config.num_epochs):
        order = torch.as_tensor(rng.permutation(num_sequences))
        for start in range(0, num_sequences, config.minibatch_size):
            index = order[start : start + config.minibatch_size]
            carried = None
            for chunk_start in range(0, num_steps, config.bptt_length):
                steps = slice(chunk_start, chunk_start + config.bptt_length)
                poses, sigmas, carried = unroll(
                    estimator,
                    z[index, steps],
                    shape[index, steps],
                    pose_before[index, steps],
                    state_before[index, steps],
                    restart[index, steps],
                    carried,
                )
                position_error, rotation_error = pose_errors(poses, true_pose[index, steps])
                sigma_position, sigma_rotation = sigmas.unbind(dim=-1)
                position_loss = (position_error**2).mean() / config.position_scale**2
                rotation_loss = (rotation_error**2).mean()
                sigma_nll = (
                    position_error.detach() ** 2 / (2 * sigma_position**2)
                    + sigma_position.log()
                    + rotation_error.detach() ** 2 / (2 * sigma_rotation**2)
                    + sigma_rotation.log()
                ).mean()
                loss = position_loss + rotation_loss + sigma_nll
                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(estimator.parameters(), config.max_grad_norm)
                optimizer.step()
                carried = (carried[0].detach(), carried[1].detach())

                chunk_stats = (
                    loss,
                    position_loss,
                    rotation_loss,
                    sigma_nll,
                    position_error.mean(),
                    rotation_error.mean(),
                    sigma_position.mean(),
                    sigma_rotation.mean(),
                )
                for name, value in zip(FIT_STAT_NAMES, chunk_stats, strict=True):
                    stats[name].append(value.item())
    return {name: float(np.mean(values)) for name, values in stats.items()}
