"""Rotations in batched numpy: 6-D representation, SO(3) sampling, distances, groups.

Matrices are (..., 3, 3) arrays; the 6-D representation is the first two columns of R,
stacked column-major ([r00, r10, r20, r01, r11, r21]).
"""

import numpy as np
from scipy.spatial.transform import Rotation


def to_6d(R: np.ndarray) -> np.ndarray:
    """(..., 3, 3) -> (..., 6): the first two columns of R."""
    R = np.asarray(R)
    return np.concatenate([R[..., :, 0], R[..., :, 1]], axis=-1)


def from_6d(r6: np.ndarray) -> np.ndarray:
    """(..., 6) -> (..., 3, 3) by Gram-Schmidt (the inverse of `to_6d` on rotations)."""
    r6 = np.asarray(r6, float)
    a, b = r6[..., :3], r6[..., 3:]
    x = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b - np.sum(x * b, axis=-1, keepdims=True) * x
    y = b / np.linalg.norm(b, axis=-1, keepdims=True)
    z = np.cross(x, y)
    return np.stack([x, y, z], axis=-1)


def rotation_angle(R: np.ndarray) -> np.ndarray:
    """Angle [rad] of rotation matrices, in [0, pi]."""
    trace = np.trace(np.asarray(R), axis1=-2, axis2=-1)
    return np.arccos(np.clip((trace - 1.0) / 2.0, -1.0, 1.0))


def rotation_distance(R_a: np.ndarray, R_b: np.ndarray) -> np.ndarray:
    """Geodesic distance d(R_a, R_b) = angle(R_a^T R_b) [rad]."""
    return rotation_angle(np.swapaxes(R_a, -1, -2) @ R_b)


def uniform_rotations(rng: np.random.Generator, n: int) -> np.ndarray:
    """n rotation matrices drawn uniformly from SO(3)."""
    return Rotation.random(n, random_state=rng).as_matrix()


def rotations_within(
    rng: np.random.Generator, R_center: np.ndarray, max_angle, min_angle=0.0
) -> np.ndarray:
    """Rotations R_center @ exp(theta k), uniform on SO(3) restricted to
    min_angle <= angle <= max_angle.

    The angle of a uniform rotation has density (1 - cos theta) / pi on [0, pi], so theta
    is drawn by inverting its CDF (theta - sin theta) / pi and the axis k uniformly; with
    max_angle >= pi and min_angle 0 this is exactly uniform on SO(3), so a curriculum that
    grows `max_angle` ends at the paper's uniform goals.
    """
    R_center = np.asarray(R_center, float)
    n = R_center.shape[0]
    max_angle = np.minimum(np.broadcast_to(np.asarray(max_angle, float), (n,)), np.pi)
    min_angle = np.minimum(np.broadcast_to(np.asarray(min_angle, float), (n,)), max_angle)
    cdf_low, cdf_high = min_angle - np.sin(min_angle), max_angle - np.sin(max_angle)
    target = cdf_low + rng.uniform(0.0, 1.0, n) * (cdf_high - cdf_low)
    theta = np.cbrt(6.0 * target)  # theta - sin(theta) ~ theta^3 / 6 near 0
    for _ in range(30):  # Newton on f(theta) = theta - sin(theta) - target
        f = theta - np.sin(theta) - target
        theta = np.clip(theta - f / np.maximum(1.0 - np.cos(theta), 1e-12), 0.0, np.pi)
    return rotations_at_angles(rng, R_center, theta)


def rotations_at_angles(
    rng: np.random.Generator, R_center: np.ndarray, angles: np.ndarray
) -> np.ndarray:
    """Rotations R_center[k] @ exp(angles[k] u_k), each u_k a uniformly random axis: (N, 3, 3)
    at exactly the given angles [rad] from R_center (N, 3, 3)."""
    angles = np.asarray(angles, float)
    axis = rng.normal(size=(len(angles), 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    return np.asarray(R_center) @ Rotation.from_rotvec(axis * angles[:, None]).as_matrix()


def octahedral_group() -> np.ndarray:
    """The 24 rotations of the cube (the paper's pi/2 discretisation of SO(3))."""
    return Rotation.create_group("O").as_matrix()
