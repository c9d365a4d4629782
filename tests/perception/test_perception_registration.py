"""Registration (FPFH + RANSAC + ICP) on synthetic partial views, its failure checks, and the
symmetry-aware errors."""

import numpy as np
import pytest
import trimesh
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from drake_dex.objects import get_object
from drake_dex.perception.point_cloud import normals_toward
from drake_dex.perception.registration import ModelCloud, RegistrationConfig, register
from drake_dex.perception.symmetry import (
    object_symmetry_group,
    pose_error_modulo_symmetry,
    rotation_error_modulo_symmetry,
)

P_WC = np.array([0.45, 0.0, 0.55])  # a viewpoint above and to the side, like the camera's


def synthetic_view(
    name: str, X_WO: RigidTransform, rng: np.random.Generator, noise_std: float = 0.001
) -> tuple[np.ndarray, np.ndarray]:
    """Surface samples of the object that face P_WC and are not occluded, with noise.

    Returns points and normals (turned toward the viewpoint) in the world frame.
    """
    mesh = get_object(name).mesh()
    mesh.apply_transform(X_WO.GetAsMatrix4())
    points, faces = trimesh.sample.sample_surface_even(mesh, 6000, radius=0.0015, seed=rng)
    to_camera = P_WC - points
    facing = np.sum(mesh.face_normals[faces] * to_camera, axis=1) > 0.2 * np.linalg.norm(
        to_camera, axis=1
    )
    origins = points[facing] + 1e-4 * to_camera[facing]
    occluded = mesh.ray.intersects_any(origins, to_camera[facing])
    points = points[facing][~occluded] + rng.normal(0.0, noise_std, (np.sum(~occluded), 3))
    return points, normals_toward(points, P_WC)


@pytest.fixture(scope="module")
def config() -> RegistrationConfig:
    return RegistrationConfig(seed=3)


@pytest.mark.parametrize("name", ["cuboid", "t_shape", "mug"])
def test_register_recovers_known_transform_from_partial_view(name, config):
    rng = np.random.default_rng(7)
    X_WO = RigidTransform(RollPitchYaw(0.4, -0.7, 2.1), [0.03, -0.02, 0.06])
    points, normals = synthetic_view(name, X_WO, rng)
    model = ModelCloud(get_object(name).mesh(), config)
    result = register(model, points, normals, config, p_WC=P_WC)
    assert result.status, result.reason
    translation_err, rotation_err = pose_error_modulo_symmetry(
        X_WO, result.X_WO_hat, get_object(name)
    )
    # 1 mm noise on a few thousand points: ICP averages it down to about a millimetre.
    assert translation_err < 0.004
    assert rotation_err < 0.05
    assert result.fitness > 0.95
    assert result.inlier_rmse < 0.0015  # the 1 mm noise, not more


def test_register_is_deterministic(config):
    rng = np.random.default_rng(11)
    X_WO = RigidTransform(RollPitchYaw(0.0, np.pi / 2, 0.5), [0.0, 0.01, 0.02])
    points, normals = synthetic_view("cuboid", X_WO, rng)
    model = ModelCloud(get_object("cuboid").mesh(), config)
    first = register(model, points, normals, config, p_WC=P_WC)
    second = register(model, points, normals, config, p_WC=P_WC)
    # Same seed, same pose (up to the rounding of Open3D's parallel reductions).
    np.testing.assert_allclose(
        first.X_WO_hat.GetAsMatrix4(), second.X_WO_hat.GetAsMatrix4(), atol=1e-9
    )


def test_too_few_points_fail_with_reason(config):
    model = ModelCloud(get_object("cube").mesh(), config)
    points = np.random.default_rng(0).uniform(-0.03, 0.03, (config.min_points - 1, 3))
    result = register(model, points, np.tile([0.0, 0.0, 1.0], (len(points), 1)), config)
    assert not result.status
    assert "too few points" in result.reason
    empty = register(model, np.zeros((0, 3)), np.zeros((0, 3)), config)
    assert not empty.status and "too few points" in empty.reason


def test_wrong_model_fails_fit_checks(config):
    # A 3.7 cm sphere cannot explain the flat 8 x 20 cm faces of the cuboid: whatever pose
    # the search settles on, most observed points are far from the sphere or disagree with
    # its normals.
    rng = np.random.default_rng(5)
    X_WO = RigidTransform(RollPitchYaw(0.0, np.pi / 2, 0.3), [0.0, 0.0, 0.02])
    points, normals = synthetic_view("cuboid", X_WO, rng)
    sphere = ModelCloud(get_object("sphere").mesh(), config)
    result = register(sphere, points, normals, config, p_WC=P_WC, table_height=0.0)
    assert not result.status
    assert "fitness" in result.reason or "rmse" in result.reason or "coverage" in result.reason
    assert result.fitness < config.min_fitness


def test_symmetry_group_orders():
    # A box with three distinct edges: identity and pi about each axis (D2).
    assert object_symmetry_group(get_object("cuboid")).order == 4
    # A cube: the rotation group of the octahedron.
    assert object_symmetry_group(get_object("cube")).order == 24
    # Cross: bars of 12, 10 and 12 cm along x, y, z: D4 about y.
    assert object_symmetry_group(get_object("cross")).order == 8
    # L-shape: arms of unequal length, no rotation maps it onto itself.
    assert object_symmetry_group(get_object("l_shape")).order == 1
    cylinder = object_symmetry_group(get_object("cylinder_short"))
    np.testing.assert_allclose(np.abs(cylinder.axis_O), [0.0, 0.0, 1.0], atol=1e-9)
    assert len(cylinder.rotations) == 2  # identity and the end-for-end flip
    assert object_symmetry_group(get_object("sphere")).spherical


def test_rotation_error_modulo_symmetry():
    cuboid = get_object("cuboid")
    R_true = RotationMatrix(RollPitchYaw(0.3, -0.2, 1.0))
    flipped = R_true @ RotationMatrix.MakeXRotation(np.pi)  # a symmetry of the box
    assert rotation_error_modulo_symmetry(R_true, flipped, cuboid) < 1e-6
    turned = R_true @ RotationMatrix.MakeZRotation(0.2)
    assert rotation_error_modulo_symmetry(R_true, turned, cuboid) == pytest.approx(0.2, abs=1e-6)
    # A quarter turn about the long axis is no symmetry of a 4 x 8 cm cross-section.
    quarter = R_true @ RotationMatrix.MakeZRotation(np.pi / 2)
    assert rotation_error_modulo_symmetry(R_true, quarter, cuboid) == pytest.approx(np.pi / 2)

    cylinder = get_object("cylinder_long")
    spun = R_true @ RotationMatrix.MakeZRotation(1.3)  # about its own axis: no error
    assert rotation_error_modulo_symmetry(R_true, spun, cylinder) < 1e-6
    upside_down = R_true @ RotationMatrix.MakeYRotation(np.pi)
    assert rotation_error_modulo_symmetry(R_true, upside_down, cylinder) < 1e-6
    tilted = R_true @ RotationMatrix.MakeXRotation(0.25) @ RotationMatrix.MakeZRotation(0.7)
    assert rotation_error_modulo_symmetry(R_true, tilted, cylinder) == pytest.approx(0.25)

    assert rotation_error_modulo_symmetry(R_true, RotationMatrix(), get_object("sphere")) == 0.0
    bent_bar = get_object("bent_bar")  # no symmetry: the plain geodesic angle
    assert rotation_error_modulo_symmetry(R_true, flipped, bent_bar) == pytest.approx(np.pi)
