"""Critic scoring of candidate grasps and final hand-base yaws (the paper's section III).

Every candidate grasp i, and with move base every final yaw psi of the hand base about the
world vertical axis, is scored with the sparse-reward head v_s of the agent's critic at
t = 0. The critic's input is built with THE observation builder for the state right after
grasping: z(0) repeats (q_i, q_d,i), the pose estimate is X_HO,i = X_OH,i^-1 (vision gives
X_WO), zero uncertainty and velocity.

Only the goal term depends on psi, and it does not depend on the grasp at all:
    R_WH(tau) = Rz(psi) R_WO R_OH,i  =>  R_OG = R_HO,i^T R_HG = R_WO^T Rz(psi)^T R_WG.
So the scorer builds the static part of the input once per grasp (shape encoding included)
and the goal part once per yaw, and factors the critic's input projections: every D2RL
layer's input weights W_x x = W_x[:, static] x_static + W_x[:, goal] x_goal, the first
computed per grasp, the second per yaw; only the hidden-to-hidden products run per
combination.
"""

from dataclasses import dataclass

import numpy as np
import torch
from pydrake.math import RigidTransform, RotationMatrix
from scipy.spatial.transform import Rotation

from drake_dex.geometry import to_6d
from drake_dex.learning.networks import TwoHeadCritic
from drake_dex.observation import (
    GOAL_DIM,
    HISTORY_LENGTH,
    POLICY_OBS_DIM,
    POSE_DIM,
    SLICES,
    ShapeEncoder,
    critic_observation,
    policy_observation,
)
from drake_dex.planning.grasp import Grasp

# Critic input indices that hold the goal (policy goal term and privileged true goal).
GOAL_INDICES = np.r_[
    np.arange(SLICES.goal.start, SLICES.goal.stop),
    np.arange(POLICY_OBS_DIM + POSE_DIM, POLICY_OBS_DIM + POSE_DIM + GOAL_DIM),
]


@dataclass
class ScoreTable:
    """Scores v_s[i, j] of grasp i with final yaw yaws[j], and the argmax."""

    values: np.ndarray  # (K, Y)
    yaws: np.ndarray  # (Y,) [rad]
    best_grasp: int
    best_yaw: int

    @property
    def best_value(self) -> float:
        return float(self.values[self.best_grasp, self.best_yaw])


def default_yaws(num: int = 90, max_yaw: float = np.pi / 2) -> np.ndarray:
    """`num` final base yaws evenly spread over [-max_yaw, max_yaw]; 0 alone when num = 1."""
    if num < 1:
        raise ValueError(f"num yaws={num} must be >= 1")
    if not (0 <= max_yaw <= np.pi / 2):
        raise ValueError(f"max_yaw={max_yaw} must be within [0, pi/2] (the paper's limit)")
    return np.zeros(1) if num == 1 else np.linspace(-max_yaw, max_yaw, num)


def _check_inputs(
    grasps: list[Grasp], X_WO: RigidTransform, R_WG: RotationMatrix, object_name: str
) -> None:
    if not grasps:
        raise ValueError("no candidate grasps to score")
    others = {g.object_name for g in grasps} - {object_name}
    if others:
        raise ValueError(
            f"grasps of {sorted(others)} cannot be scored by an agent trained for {object_name!r}"
        )
    if not np.all(np.isfinite(X_WO.GetAsMatrix4())):
        raise ValueError(f"object pose estimate X_WO is not finite: {X_WO.GetAsMatrix4().tolist()}")
    if not np.all(np.isfinite(R_WG.matrix())):
        raise ValueError(f"goal R_WG is not finite: {R_WG.matrix().tolist()}")


def static_critic_inputs(grasps: list[Grasp], encoder: ShapeEncoder) -> np.ndarray:
    """(K, 374) critic inputs at t = 0 with a zero goal; the goal entries are filled later."""
    X_HO = np.stack([g.X_HO.GetAsMatrix4() for g in grasps])
    q = np.stack([g.q for g in grasps])
    q_d = np.stack([g.q_desired for g in grasps])
    z = np.repeat(np.concatenate([q, q_d], axis=1)[:, None, :], HISTORY_LENGTH, axis=1)
    R_HG = X_HO[:, :3, :3]  # a goal equal to the object orientation: goal term = identity
    policy = policy_observation(z, X_HO, R_HG, np.zeros((len(grasps), 2)), encoder.encode(X_HO))
    return critic_observation(policy, X_HO, R_HG, np.zeros((len(grasps), 6)))


def trial_critic_inputs(
    grasps: list[Grasp], grasp_index: np.ndarray, R_HG: np.ndarray, encoder: ShapeEncoder
) -> np.ndarray:
    """(n, 374) the scorer's critic inputs for fixed-wrist trials (grasp_index[k], R_HG[k]):
    what `score_grasps` feeds the critic for that grasp and goal at zero yaw."""
    grasp_index = np.asarray(grasp_index, dtype=int)
    static = static_critic_inputs(grasps, encoder)[grasp_index]
    R_HO = np.stack([grasps[g].X_HO.rotation().matrix() for g in grasp_index])
    g = to_6d(np.swapaxes(R_HO, 1, 2) @ np.asarray(R_HG, float))  # R_OG = R_HO^T R_HG
    static[:, GOAL_INDICES] = np.concatenate([g, g], axis=1)
    return static.astype(np.float32)


def yaw_rotations(yaws: np.ndarray) -> np.ndarray:
    """(Y, 3, 3) rotations Rz(psi) about the world vertical axis."""
    return Rotation.from_euler("z", np.asarray(yaws, float)[:, None]).as_matrix()


def goal_inputs(X_WO: RigidTransform, R_WG: RotationMatrix, yaws: np.ndarray) -> np.ndarray:
    """(Y, 12) goal entries per yaw: R_OG = R_WO^T Rz(psi)^T R_WG, twice (policy, privileged)."""
    R_WO, R_WG = X_WO.rotation().matrix(), R_WG.matrix()
    Rz = yaw_rotations(yaws)
    R_OG = R_WO.T[None] @ np.swapaxes(Rz, 1, 2) @ R_WG[None]
    g = to_6d(R_OG)
    return np.concatenate([g, g], axis=1).astype(np.float32)


@torch.no_grad()
def factored_values(
    critic: TwoHeadCritic, static: np.ndarray, goals: np.ndarray, chunk_rows: int = 2048
) -> np.ndarray:
    """v_s for every (grasp, yaw) pair, (K, Y), with the input projections factored."""
    normalizer = critic.obs_normalizer
    mean, std = normalizer.mean, torch.sqrt(normalizer.var + normalizer.epsilon)
    goal_index = torch.as_tensor(GOAL_INDICES)
    static_mask = torch.ones(static.shape[1], dtype=torch.bool)
    static_mask[goal_index] = False
    xs = ((torch.as_tensor(static, dtype=torch.float64) - mean) / std).clamp(
        -normalizer.clip, normalizer.clip
    )
    xs = xs[:, static_mask].float()  # (K, S)
    xg = (torch.as_tensor(goals, dtype=torch.float64) - mean[goal_index]) / std[goal_index]
    xg = xg.clamp(-normalizer.clip, normalizer.clip).float()  # (Y, 12)
    net = critic.value_net
    C = static.shape[1]
    # Input projections: per grasp (with the bias) and per yaw, for every layer.
    per_grasp, per_yaw, W_h = [], [], []
    for k, layer in enumerate(net.hidden):
        W_x = layer.weight[:, -C:] if k > 0 else layer.weight
        per_grasp.append(xs @ W_x[:, static_mask].T + layer.bias)
        per_yaw.append(xg @ W_x[:, goal_index].T)
        W_h.append(layer.weight[:, : layer.in_features - C].T.contiguous() if k > 0 else None)
    W_out, b_out = net.output.weight[1].contiguous(), net.output.bias[1]
    K, Y = xs.shape[0], xg.shape[0]
    # Blocks of grasps keep the (rows x width) activations in cache.
    block = max(1, chunk_rows // Y)
    values = torch.empty(K, Y)
    for start in range(0, K, block):
        stop = min(K, start + block)
        h = None
        for k in range(len(net.hidden)):
            pre = (per_grasp[k][start:stop, None, :] + per_yaw[k][None, :, :]).view(
                -1, per_yaw[k].shape[-1]
            )
            if h is not None:
                pre.addmm_(h, W_h[k])
            h = _elu_(pre)
        values[start:stop] = (h @ W_out + b_out).reshape(stop - start, Y)
    return values.numpy()


def _elu_(x: torch.Tensor) -> torch.Tensor:
    """ELU in place, as max(x, 0) + exp(min(x, 0)) - 1: a third faster than torch's on CPU
    (whose expm1 is slow) and within 6e-8 of it."""
    negative_part = torch.clamp(x, max=0.0).exp_().sub_(1.0)
    return x.clamp_(min=0.0).add_(negative_part)


@torch.no_grad()
def naive_values(
    critic: TwoHeadCritic,
    grasps: list[Grasp],
    X_WO: RigidTransform,
    R_WG: RotationMatrix,
    yaws: np.ndarray,
    encoder: ShapeEncoder,
) -> np.ndarray:
    """Reference: the full observation and one forward pass per combination, (K, Y)."""
    K, Y = len(grasps), len(yaws)
    X_HO = np.stack([g.X_HO.GetAsMatrix4() for g in grasps])
    X_OH = np.stack([g.X_OH.GetAsMatrix4() for g in grasps])
    q = np.stack([g.q for g in grasps])
    q_d = np.stack([g.q_desired for g in grasps])
    X_HO_all = np.repeat(X_HO, Y, axis=0)
    R_WH0 = X_WO.rotation().matrix()[None] @ X_OH[:, :3, :3]  # (K, 3, 3)
    Rz = yaw_rotations(yaws)
    R_WH_final = Rz[None] @ R_WH0[:, None]  # (K, Y, 3, 3)
    R_HG = (np.swapaxes(R_WH_final, -1, -2) @ R_WG.matrix()).reshape(K * Y, 3, 3)
    z = np.repeat(np.concatenate([q, q_d], axis=1)[:, None, :], HISTORY_LENGTH, axis=1)
    z = np.repeat(z, Y, axis=0)
    shape = encoder.encode(X_HO_all)
    policy = policy_observation(z, X_HO_all, R_HG, np.zeros((K * Y, 2)), shape)
    critic_obs = critic_observation(policy, X_HO_all, R_HG, np.zeros((K * Y, 6)))
    _, v_s = critic(torch.as_tensor(critic_obs))
    return v_s.numpy().reshape(K, Y)


def score_grasps(
    critic: TwoHeadCritic,
    encoder: ShapeEncoder,
    grasps: list[Grasp],
    X_WO: RigidTransform,
    R_WG: RotationMatrix,
    yaws: np.ndarray,
    reachable: np.ndarray | None = None,
) -> ScoreTable:
    """Scores all (grasp, yaw) combinations; `reachable` (K, Y) masks out final hand poses
    the arm cannot reach. Returns the table and the argmax."""
    _check_inputs(grasps, X_WO, R_WG, encoder.name)
    values = factored_values(
        critic, static_critic_inputs(grasps, encoder), goal_inputs(X_WO, R_WG, yaws)
    )
    masked = values if reachable is None else np.where(reachable, values, -np.inf)
    if not np.any(np.isfinite(masked)):
        raise ValueError("no reachable (grasp, yaw) combination to choose from")
    i, j = np.unravel_index(int(np.argmax(masked)), masked.shape)
    return ScoreTable(values=values, yaws=np.asarray(yaws), best_grasp=int(i), best_yaw=int(j))


def hand_poses(
    grasp: Grasp, X_WO: RigidTransform, yaw: float
) -> tuple[RigidTransform, RigidTransform]:
    """(X_WH(0), X_WH(tau)): the grasp pose and the same pose turned by `yaw` about the world
    vertical axis through the hand base."""
    X_WH0 = X_WO @ grasp.X_OH
    R_final = RotationMatrix.MakeZRotation(yaw) @ X_WH0.rotation()
    return X_WH0, RigidTransform(R_final, X_WH0.translation())


def goal_in_hand(X_WH_final: RigidTransform, R_WG: RotationMatrix) -> RotationMatrix:
    """R_HG = R_WH(tau)^T R_WG."""
    return X_WH_final.rotation().inverse() @ R_WG
