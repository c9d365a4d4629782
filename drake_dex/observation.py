"""THE observation builder: the training environment, the deployed PolicySystem and the
critic scorer all turn (joint history, estimated pose, goal, object shape) into the
agent's input with these functions, so training and deployment cannot drift apart.

Policy input (REFERENCE section 4), 353 values per environment:
    joint    144  6 samples x (q 12, q_d - q 12), oldest first
    goal       6  6-D rotation R_OG = R_HO_hat^T R_HG (goal relative to the estimate)
    shape    192  64 points fixed in H (a 4^3 grid) x vector to the closest object surface
                  point at the estimated pose, in H
    pose       9  estimated p_HO (3) and R_HO (6-D)
    sigma      2  estimator uncertainty (position, rotation)
Critic input: the policy input plus privileged values that are also known at t = 0 for a
planned grasp (so scoring can evaluate it): true pose (9), true goal rotation (6) and the
object's spatial velocity in H (6, zero at t = 0): 374 values.
"""

import numpy as np
from scipy.spatial import cKDTree

from drake_dex.geometry import from_6d, to_6d
from drake_dex.objects import ObjectSpec

NUM_JOINTS = 12
HISTORY_LENGTH = 6
JOINT_DIM = HISTORY_LENGTH * 2 * NUM_JOINTS  # 144
GOAL_DIM = 6
SHAPE_POINTS = 64
SHAPE_DIM = 3 * SHAPE_POINTS  # 192
POSE_DIM = 9
SIGMA_DIM = 2
POLICY_OBS_DIM = JOINT_DIM + GOAL_DIM + SHAPE_DIM + POSE_DIM + SIGMA_DIM  # 353
PRIVILEGED_DIM = POSE_DIM + GOAL_DIM + 6
CRITIC_OBS_DIM = POLICY_OBS_DIM + PRIVILEGED_DIM  # 374


class SLICES:
    """Where each piece sits in the policy observation."""

    joint = slice(0, JOINT_DIM)
    goal = slice(JOINT_DIM, JOINT_DIM + GOAL_DIM)
    shape = slice(JOINT_DIM + GOAL_DIM, JOINT_DIM + GOAL_DIM + SHAPE_DIM)
    pose = slice(JOINT_DIM + GOAL_DIM + SHAPE_DIM, POLICY_OBS_DIM - SIGMA_DIM)
    sigma = slice(POLICY_OBS_DIM - SIGMA_DIM, POLICY_OBS_DIM)


def shape_grid_H() -> np.ndarray:
    """The 64 points fixed in H: a 4 x 4 x 4 grid over the grasp region below the palm."""
    x = np.linspace(-0.06, 0.06, 4)
    y = np.linspace(-0.07, 0.07, 4)
    z = np.linspace(0.12, 0.27, 4)
    return np.stack(np.meshgrid(x, y, z, indexing="ij"), axis=-1).reshape(-1, 3)


# Queries from this many points on run on every core.
_PARALLEL_QUERY_POINTS = 4096


class ShapeEncoder:
    """Vector basis-point-set encoding of one object: grid points to the closest surface point.

    The surface is a dense, seeded sample of the object's mesh (a KD-tree in O), so a query
    is a vectorised nearest-neighbour lookup, accurate to the sample spacing (~2 mm).
    """

    def __init__(self, spec: ObjectSpec, num_surface_points: int = 6000, seed: int = 0):
        mesh = spec.mesh()
        import trimesh

        points, _ = trimesh.sample.sample_surface_even(mesh, num_surface_points, seed=seed)
        self.name = spec.name
        self._surface_O = np.asarray(points)
        self._tree = cKDTree(self._surface_O)
        self._grid_H = shape_grid_H()

    def encode(self, X_HO: np.ndarray) -> np.ndarray:
        """(N, 4, 4) object poses in H -> (N, 192) vectors (grid point -> surface), in H."""
        X_HO = np.asarray(X_HO, float)
        R_HO, p_HO = X_HO[:, :3, :3], X_HO[:, :3, 3]
        # Grid points in O, as rows: p_O^T = (g_H - p_HO)^T R_HO.
        g_O = (self._grid_H[None] - p_HO[:, None]) @ R_HO
        points = g_O.reshape(-1, 3)
        # Threads pay off only for a large batch (scoring); the env's batches are small.
        workers = -1 if len(points) >= _PARALLEL_QUERY_POINTS else 1
        _, index = self._tree.query(points, workers=workers)
        s_O = self._surface_O[index].reshape(g_O.shape)
        v_H = (s_O - g_O) @ np.swapaxes(R_HO, 1, 2)
        return v_H.reshape(len(X_HO), SHAPE_DIM)


def joint_features(z: np.ndarray) -> np.ndarray:
    """(N, 6, 24) samples of [q, q_d] -> (N, 144) of [q, q_d - q] per sample."""
    z = np.asarray(z, float)
    q, q_d = z[..., :NUM_JOINTS], z[..., NUM_JOINTS:]
    return np.concatenate([q, q_d - q], axis=-1).reshape(len(z), JOINT_DIM)


def pose_features(X_HO: np.ndarray) -> np.ndarray:
    """(N, 4, 4) -> (N, 9): position and 6-D rotation."""
    X_HO = np.asarray(X_HO, float)
    return np.concatenate([X_HO[:, :3, 3], to_6d(X_HO[:, :3, :3])], axis=-1)


def pose_matrices(pose9: np.ndarray) -> np.ndarray:
    """(N, 9) position + 6-D rotation -> (N, 4, 4): the inverse of `pose_features`."""
    pose9 = np.asarray(pose9, float)
    X = np.tile(np.eye(4), (len(pose9), 1, 1))
    X[:, :3, 3] = pose9[:, :3]
    X[:, :3, :3] = from_6d(pose9[:, 3:])
    return X


def goal_features(R_HO: np.ndarray, R_HG: np.ndarray) -> np.ndarray:
    """6-D rotation of the goal relative to the object orientation, R_OG = R_HO^T R_HG."""
    return to_6d(np.swapaxes(R_HO, -1, -2) @ R_HG)


def policy_observation(
    z: np.ndarray,
    X_HO_estimate: np.ndarray,
    R_HG: np.ndarray,
    sigma: np.ndarray,
    shape_encoding: np.ndarray,
) -> np.ndarray:
    """The policy input (N, 353); `shape_encoding` is `ShapeEncoder.encode(X_HO_estimate)`."""
    X = np.asarray(X_HO_estimate, float)
    obs = np.concatenate(
        [
            joint_features(z),
            goal_features(X[:, :3, :3], R_HG),
            shape_encoding,
            pose_features(X),
            np.asarray(sigma, float),
        ],
        axis=-1,
    )
    return obs.astype(np.float32)


def critic_observation(
    policy_obs: np.ndarray, X_HO_true: np.ndarray, R_HG: np.ndarray, V_HO: np.ndarray
) -> np.ndarray:
    """The critic input (N, 374): policy input + true pose, true goal rotation, velocity."""
    X = np.asarray(X_HO_true, float)
    return np.concatenate(
        [policy_obs, pose_features(X), goal_features(X[:, :3, :3], R_HG), np.asarray(V_HO, float)],
        axis=-1,
    ).astype(np.float32)
