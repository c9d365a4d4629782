"""The simulated depth camera, its noise model, the crop, and the PoseEstimator fed by it."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.sensors import CameraInfo, ImageDepth32F

from drake_dex.objects import get_object
from drake_dex.perception.camera import (
    CameraConfig,
    DepthNoise,
    DepthNoiseConfig,
    MakePerceptionScene,
)
from drake_dex.perception.point_cloud import CropConfig, ObjectCloudCropper, crop_object_points
from drake_dex.perception.pose_estimator import EstimateStatus, PoseEstimator
from drake_dex.perception.symmetry import pose_error_modulo_symmetry

INFO = CameraInfo(160, 120, np.deg2rad(45.0))


def noisy_depth(depth: np.ndarray, config: DepthNoiseConfig, seed: int | None = None) -> np.ndarray:
    noise = DepthNoise(INFO, config)
    context = noise.CreateDefaultContext()
    if seed is not None:
        noise.set_seed(context, seed)
    image = ImageDepth32F(INFO.width(), INFO.height())
    image.mutable_data[:, :, 0] = depth
    noise.depth_image_input.FixValue(context, image)
    return noise.noisy_depth_image_output.Eval(context).data[:, :, 0].copy()


def plane_depth(tilt: float, distance: float = 0.7) -> np.ndarray:
    """Depth image of a plane through (0, 0, distance) in the camera frame, tilted about x."""
    u, v = np.meshgrid(np.arange(INFO.width()), np.arange(INFO.height()))
    ray = np.stack(
        [
            (u - INFO.center_x()) / INFO.focal_x(),
            (v - INFO.center_y()) / INFO.focal_y(),
            np.ones(u.shape),
        ],
        axis=-1,
    )
    normal = np.array([0.0, np.sin(tilt), -np.cos(tilt)])
    return (normal @ [0.0, 0.0, distance]) / (ray @ normal)


def test_camera_looks_at_its_target():
    config = CameraConfig(position_W=[0.4, 0.1, 0.6], target_W=[0.0, 0.0, 0.0])
    X_WC = config.X_WC
    optical_axis = X_WC.rotation().col(2)
    to_target = -np.array(config.position_W) / np.linalg.norm(config.position_W)
    np.testing.assert_allclose(optical_axis, to_target, atol=1e-12)
    assert X_WC.rotation().col(1)[2] < 0  # image "down" points down in the world
    with pytest.raises(ValueError, match="straight down"):
        CameraConfig(position_W=[0.0, 0.0, 0.7], target_W=[0.0, 0.0, 0.0])


def test_depth_noise_std_grows_with_depth_and_is_seeded():
    # A fronto-parallel plane has the same depth d at every pixel and is seen head-on, so no
    # pixel drops out and the noise std is std_base + std_quadratic d^2 everywhere.
    config = DepthNoiseConfig(std_base=0.0005, std_quadratic=0.002, seed=4)
    for d in (0.5, 1.0):
        depth = np.full((INFO.height(), INFO.width()), d)
        noisy = noisy_depth(depth, config)
        assert np.all(np.isfinite(noisy))
        expected = 0.0005 + 0.002 * d**2
        assert np.std(noisy - depth) == pytest.approx(expected, rel=0.03)
        assert abs(np.mean(noisy - depth)) < 3 * expected / np.sqrt(depth.size)
    depth = np.full((INFO.height(), INFO.width()), 0.7)
    np.testing.assert_array_equal(noisy_depth(depth, config), noisy_depth(depth, config))
    assert not np.array_equal(noisy_depth(depth, config), noisy_depth(depth, config, seed=5))


def test_grazing_pixels_drop_out():
    config = DepthNoiseConfig(grazing_angle_deg=75.0)
    center = (slice(50, 70), slice(70, 90))  # rays within ~3 deg of the optical axis
    steep = noisy_depth(plane_depth(np.deg2rad(82.0)), config)
    assert np.all(np.isnan(steep[center]))  # seen at ~82 deg > 75 deg
    oblique = noisy_depth(plane_depth(np.deg2rad(45.0)), config)
    assert np.all(np.isfinite(oblique[center]))  # seen at ~45 deg


def test_crop_keeps_the_object_cluster():
    rng = np.random.default_rng(2)
    table = np.column_stack([rng.uniform(-0.3, 0.3, (5000, 2)), rng.normal(0.0, 0.001, 5000)])
    box = rng.uniform([-0.02, -0.03, 0.01], [0.02, 0.03, 0.05], (3000, 3))
    background = rng.uniform([0.5, 0.5, 0.0], [0.8, 0.8, 0.3], (500, 3))  # outside the box
    stray = np.array([[0.2, 0.2, 0.1], [-0.2, 0.1, 0.2]])  # isolated returns
    no_return = np.full((10, 3), np.inf)
    cloud = np.vstack([table, box, background, stray, no_return])
    points = crop_object_points(cloud, CropConfig())
    assert len(points) > 500
    assert np.all(points[:, 2] > 0.006)
    assert np.all(np.abs(points[:, :2]) < [0.021, 0.031])  # only the box's points


def make_pipeline(object_name: str, X_WO: RigidTransform) -> Diagram:
    """Scene -> ObjectCloudCropper -> PoseEstimator, with the estimator's outputs exported."""
    scene = MakePerceptionScene(object_name, X_WO, CameraConfig(width=480, height=360))
    builder = DiagramBuilder()
    scene_system = builder.AddNamedSystem("scene", scene.diagram)
    cropper = builder.AddNamedSystem("cropper", ObjectCloudCropper())
    estimator = builder.AddNamedSystem("pose_estimator", PoseEstimator(get_object(object_name)))
    builder.Connect(scene_system.GetOutputPort("cloud_W"), cropper.cloud_W_input)
    builder.Connect(scene_system.GetOutputPort("X_WC"), cropper.X_WC_input)
    builder.Connect(cropper.object_cloud_W_output, estimator.cloud_W_input)
    builder.Connect(scene_system.GetOutputPort("X_WC"), estimator.X_WC_input)
    builder.ExportOutput(scene_system.GetOutputPort("depth_image"), "depth_image")
    builder.ExportOutput(cropper.object_cloud_W_output, "object_cloud_W")
    for port in ("X_WO_estimate", "fitness", "inlier_rmse", "status"):
        builder.ExportOutput(estimator.GetOutputPort(port), port)
    return builder.Build()


def test_pose_estimator_in_diagram_recovers_cuboid_pose():
    # The cuboid lying on its 8 x 20 cm face: its origin is 2 cm above the table.
    X_WO = RigidTransform(RollPitchYaw(0.0, np.pi / 2, 0.4), [0.02, -0.01, 0.02])
    diagram = make_pipeline("cuboid", X_WO)
    context = diagram.CreateDefaultContext()
    depth = diagram.GetOutputPort("depth_image").Eval(context).data
    assert np.any(np.isnan(depth))  # grazing dropout along the silhouette
    cloud = diagram.GetOutputPort("object_cloud_W").Eval(context)
    assert cloud.has_normals()
    # Cropped in the world frame: above the table margin, up to the 4 cm top face.
    z = cloud.xyzs()[2]
    assert z.min() > 0.006 and z.max() == pytest.approx(0.04, abs=0.004)

    status = diagram.GetOutputPort("status").Eval(context)
    assert isinstance(status, EstimateStatus)
    assert status.ok, status.reason
    X_WO_hat = diagram.GetOutputPort("X_WO_estimate").Eval(context)
    translation_err, rotation_err = pose_error_modulo_symmetry(X_WO, X_WO_hat, get_object("cuboid"))
    assert translation_err < 0.01
    assert rotation_err < 0.1
    assert diagram.GetOutputPort("fitness").Eval(context)[0] > 0.9
    assert diagram.GetOutputPort("inlier_rmse").Eval(context)[0] < 0.0025


def test_pose_estimator_reports_object_out_of_view():
    X_WO = RigidTransform([0.0, 2.0, 0.02])  # far beside the table, outside the image
    diagram = make_pipeline("cube", X_WO)
    context = diagram.CreateDefaultContext()
    status = diagram.GetOutputPort("status").Eval(context)
    assert not status.ok
    assert "too few points" in status.reason
    assert status.num_points == 0
