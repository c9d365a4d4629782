"""Rotational symmetry of an object's surface and pose errors measured modulo that symmetry.

A pose estimate of a symmetric object is only defined up to the object's symmetry group: a
box seen from above looks the same turned by pi about any of its axes, a cylinder turned
about its axis. The group is detected from the surface mesh itself (rotations about the
origin of O that map the surface onto itself), which covers the primitives and the
compounds alike: candidates are the octahedral group (in O's axes and in the principal axes
of inertia) and continuous rotations about those axes.
"""

from dataclasses import dataclass
from functools import cache

import numpy as np
import open3d as o3d
import trimesh
from pydrake.math import RigidTransform, RotationMatrix

from drake_dex.objects import ObjectSpec, get_object, is_registered


@dataclass
class SymmetryConfig:
    """How a symmetry is tested against the mesh."""

    tolerance: float = 1e-3  # [m] largest surface distance of a rotated surface sample
    num_samples: int = 3000  # surface samples tested per candidate rotation
    test_angles: tuple[float, ...] = (0.61, 2.3)  # [rad] generic angles probing a continuum
    seed: int = 0  # seed of the surface samples


@dataclass
class SymmetryGroup:
    """Rotations R_OS (about the origin of O) that map the object's surface onto itself.

    Attributes:
        rotations: Discrete elements (3 x 3), identity first. With a continuous axis only one
            element per image of the axis is kept (the rest differ by a twist about it).
        axis_O: Unit axis of a continuous rotational symmetry (cylinder, capsule), or None.
        spherical: Every rotation is a symmetry (sphere): the rotation error is always 0.
    """

    rotations: list[np.ndarray]
    axis_O: np.ndarray | None = None
    spherical: bool = False

    @property
    def order(self) -> float:
        """Number of elements: `inf` for a continuous group."""
        if self.spherical or self.axis_O is not None:
            return float("inf")
        return float(len(self.rotations))


def octahedral_group() -> list[np.ndarray]:
    """The 24 rotations of the cube: signed permutation matrices with determinant +1."""
    rotations = []
    for perm in ([0, 1, 2], [0, 2, 1], [1, 0, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0]):
        for signs in np.ndindex(2, 2, 2):
            R = np.zeros((3, 3))
            R[range(3), perm] = 1.0 - 2.0 * np.asarray(signs)
            if np.linalg.det(R) > 0:
                rotations.append(R)
    rotations.sort(key=lambda R: -np.trace(R))  # identity first
    return rotations


def _axis_angle_matrix(axis: np.ndarray, angle: float) -> np.ndarray:
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def principal_axes(mesh: trimesh.Trimesh) -> np.ndarray:
    """Columns: principal axes of inertia (about the centroid), a right-handed frame."""
    _, vectors = np.linalg.eigh(np.asarray(mesh.moment_inertia))
    if np.linalg.det(vectors) < 0:
        vectors[:, 2] *= -1
    return vectors


def _unique(rotations: list[np.ndarray], atol: float = 1e-6) -> list[np.ndarray]:
    kept: list[np.ndarray] = []
    for R in rotations:
        if not any(np.allclose(R, K, atol=atol) for K in kept):
            kept.append(R)
    return kept


def candidate_rotations(mesh: trimesh.Trimesh) -> list[np.ndarray]:
    """The octahedral group in O's axes and in the principal axes of inertia, identity first.

    These are the symmetries a compound of axis-aligned primitives can have, and the
    rotations a partial view most often confuses with the true one.
    """
    R_OP = principal_axes(mesh)
    octahedral = octahedral_group()
    return _unique(octahedral + [R_OP @ g @ R_OP.T for g in octahedral])


def distinct_modulo_symmetry(rotations: list[np.ndarray], group: SymmetryGroup) -> list[np.ndarray]:
    """One rotation R_OS per class of rotations that differ only by an element of `group`."""
    kept: list[np.ndarray] = []
    for R in rotations:
        if all(rotation_error_modulo_symmetry(K, R, group) > 1e-6 for K in kept):
            kept.append(R)
    return kept


def symmetry_group(mesh: trimesh.Trimesh, config: SymmetryConfig | None = None) -> SymmetryGroup:
    """Detects the rotational symmetry group of a closed surface about the origin of O.

    A candidate rotation R is a symmetry when every rotated surface sample R p lies within
    `config.tolerance` of the surface: for a closed surface of equal area this one-sided test
    means R maps the surface onto itself.

    Args:
        mesh: The surface in the object frame O.
        config: Tolerance and sampling of the test.

    Returns:
        The detected group.
    """
    config = config or SymmetryConfig()
    rng = np.random.default_rng(config.seed)
    samples, _ = trimesh.sample.sample_surface(mesh, config.num_samples, seed=rng)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(np.asarray(mesh.vertices, dtype=np.float32)),
        o3d.core.Tensor(np.asarray(mesh.faces, dtype=np.uint32)),
    )

    def is_symmetry(R: np.ndarray) -> bool:
        rotated = o3d.core.Tensor((samples @ R.T).astype(np.float32))
        return float(scene.compute_distance(rotated).numpy().max()) <= config.tolerance

    R_OP = principal_axes(mesh)
    discrete = [R for R in candidate_rotations(mesh) if is_symmetry(R)]
    axes: list[np.ndarray] = []
    for a in [*np.eye(3), *R_OP.T]:  # distinct lines through the origin
        if not any(abs(a @ b) > 1.0 - 1e-6 for b in axes):
            axes.append(a)
    continuous = [
        a for a in axes if all(is_symmetry(_axis_angle_matrix(a, t)) for t in config.test_angles)
    ]
    if len(continuous) >= 2:
        return SymmetryGroup(rotations=[np.eye(3)], spherical=True)
    if continuous:
        axis = continuous[0]
        kept: list[np.ndarray] = []
        for R in discrete:  # one element per image of the axis (+a or -a)
            if not any(np.allclose(R @ axis, K @ axis, atol=1e-6) for K in kept):
                kept.append(R)
        return SymmetryGroup(rotations=kept, axis_O=axis)
    return SymmetryGroup(rotations=discrete)


@cache
def _registered_object_group(name: str) -> SymmetryGroup:
    return symmetry_group(get_object(name).mesh())


def object_symmetry_group(spec: ObjectSpec) -> SymmetryGroup:
    """The symmetry group of an object (cached for registered, unmodified objects)."""
    return (
        _registered_object_group(spec.name) if is_registered(spec) else symmetry_group(spec.mesh())
    )


def _as_matrix(R: RotationMatrix | np.ndarray) -> np.ndarray:
    return R.matrix() if isinstance(R, RotationMatrix) else np.asarray(R, dtype=float)


def rotation_error_modulo_symmetry(
    R_true: RotationMatrix | np.ndarray,
    R_est: RotationMatrix | np.ndarray,
    spec: ObjectSpec | SymmetryGroup,
) -> float:
    """Smallest rotation angle [rad] between R_est and any pose equivalent to R_true.

    The poses equivalent to R_WO are R_WO R_OS for S in the symmetry group. For a continuous
    symmetry about the axis a, the smallest angle over the twists about a equals the angle
    between a and (R_OS^T R_true^T R_est) a (swing-twist decomposition): only the axis counts.

    Args:
        R_true: True orientation R_WO.
        R_est: Estimated orientation R_WO.
        spec: The object (its group is detected from its mesh) or a precomputed group.

    Returns:
        The error in [0, pi].
    """
    group = spec if isinstance(spec, SymmetryGroup) else object_symmetry_group(spec)
    return float(
        rotation_distances_modulo_symmetry(
            _as_matrix(R_true)[None], _as_matrix(R_est)[None], group
        )[0]
    )


def rotation_distances_modulo_symmetry(
    R_a: np.ndarray, R_b: np.ndarray, group: SymmetryGroup
) -> np.ndarray:
    """Batched `rotation_error_modulo_symmetry`: (N, 3, 3) orientations of the object in one
    frame (R_a: the object, R_b: the goal or an estimate) -> (N,) angles [rad] in [0, pi]."""
    R_a, R_b = np.asarray(R_a, float), np.asarray(R_b, float)
    if group.spherical:
        return np.zeros(len(R_a))
    R_delta = np.swapaxes(R_a, -1, -2) @ R_b
    M = np.einsum("gji,njk->ngik", np.stack(group.rotations), R_delta)  # R_OS^T R_delta
    if group.axis_O is None:
        cosine = (np.trace(M, axis1=-2, axis2=-1) - 1.0) / 2.0
    else:
        a = group.axis_O
        cosine = np.einsum("i,ngij,j->ng", a, M, a)
    return np.arccos(np.clip(cosine, -1.0, 1.0)).min(axis=1)


def pose_error_modulo_symmetry(
    X_true: RigidTransform, X_est: RigidTransform, spec: ObjectSpec | SymmetryGroup
) -> tuple[float, float]:
    """(translation error of the object origin [m], rotation error modulo symmetry [rad]).

    The symmetries are rotations about the origin of O, so the origin's error does not
    depend on which equivalent pose is compared.
    """
    translation = float(np.linalg.norm(X_true.translation() - X_est.translation()))
    return translation, rotation_error_modulo_symmetry(X_true.rotation(), X_est.rotation(), spec)
