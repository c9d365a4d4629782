"""A simulated depth camera above the table: rendering, a depth noise model, the point cloud.

The camera is a Drake `RgbdSensor` rendered by VTK (works headless). `DepthNoise` turns the
ideal depth image into a measured one: Gaussian noise whose standard deviation grows with
the depth, and dropout of the pixels seen at grazing angles (where real structured-light
and stereo sensors return nothing). `DepthImageToPointCloud` back-projects the measured
image into the world frame.
"""

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    ClippingRange,
    DepthRange,
    DepthRenderCamera,
    MakeRenderEngineVtk,
    RenderCameraCore,
    RenderEngineVtkParams,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import RigidBody
from pydrake.perception import BaseField, DepthImageToPointCloud
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.sensors import CameraInfo, ImageDepth32F, PixelType, RgbdSensor

from drake_dex.assets import TABLE_URL, ConfigureParser, add_object
from drake_dex.objects import get_object

RENDERER_NAME = "perception_vtk"


@dataclass
class DepthNoiseConfig:
    """Depth measurement errors of the camera."""

    std_base: float = 0.0005  # [m] noise standard deviation at zero depth
    std_quadratic: float = 0.0015  # [m/m^2] growth of the std with depth^2 (stereo-like)
    grazing_angle_deg: float = 75.0  # pixels whose surface is seen beyond this angle drop out
    seed: int = 0  # the noise is a deterministic function of (seed, true image)

    def __post_init__(self) -> None:
        for name in ("std_base", "std_quadratic"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"depth noise {name}={value} must be >= 0")
        if not 0.0 < self.grazing_angle_deg <= 90.0:
            raise ValueError(f"grazing_angle_deg={self.grazing_angle_deg} must be in (0, 90]")

    def std(self, depth: np.ndarray) -> np.ndarray:
        """Noise standard deviation [m] at the given depths [m]."""
        return self.std_base + self.std_quadratic * depth**2


@dataclass
class CameraConfig:
    """A depth camera looking at a target point on the table."""

    position_W: list[float] = field(default_factory=lambda: [0.42, 0.0, 0.58])  # p_WC [m]
    target_W: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.03])  # looked-at [m]
    width: int = 640  # [pixels]
    height: int = 480  # [pixels]
    fov_y_deg: float = 45.0  # vertical field of view [deg]
    depth_min: float = 0.1  # [m] nearer returns are invalid
    depth_max: float = 2.0  # [m] farther returns are invalid
    noise: DepthNoiseConfig = field(default_factory=DepthNoiseConfig)

    def __post_init__(self) -> None:
        if self.width < 1 or self.height < 1:
            raise ValueError(f"camera resolution {self.width} x {self.height} must be positive")
        if not 1.0 <= self.fov_y_deg <= 170.0:
            raise ValueError(f"camera fov_y_deg={self.fov_y_deg} must be in [1, 170]")
        if not 0.0 < self.depth_min < self.depth_max:
            raise ValueError(f"camera depth range [{self.depth_min}, {self.depth_max}] is empty")
        view = np.asarray(self.target_W, float) - np.asarray(self.position_W, float)
        if np.linalg.norm(view[:2]) < 1e-6 * np.linalg.norm(view):
            raise ValueError("camera must not look straight down: its image 'up' is undefined")

    @property
    def X_WC(self) -> RigidTransform:
        """Camera pose: +z along the optical axis, +x right and +y down in the image."""
        p_WC = np.asarray(self.position_W, float)
        z = np.asarray(self.target_W, float) - p_WC
        z /= np.linalg.norm(z)
        down = np.array([0.0, 0.0, -1.0])
        y = down - (down @ z) * z
        y /= np.linalg.norm(y)
        return RigidTransform(RotationMatrix(np.column_stack([np.cross(y, z), y, z])), p_WC)

    def camera_info(self) -> CameraInfo:
        return CameraInfo(self.width, self.height, np.deg2rad(self.fov_y_deg))

    def depth_camera(self) -> DepthRenderCamera:
        core = RenderCameraCore(
            RENDERER_NAME,
            self.camera_info(),
            ClippingRange(0.5 * self.depth_min, 1.5 * self.depth_max),
            RigidTransform(),
        )
        return DepthRenderCamera(core, DepthRange(self.depth_min, self.depth_max))


def grazing_angles(depth: np.ndarray, info: CameraInfo) -> np.ndarray:
    """Angle [rad] between each pixel's viewing ray and the surface normal (NaN if unknown).

    The normal is the cross product of the differences of the back-projected points along
    the image rows and columns (central inside, one-sided on the border); across a depth
    discontinuity it comes out grazing, so the dropout also removes the "flying pixels" of
    silhouette edges, and next to a pixel without return it is unknown.
    """
    h, w = depth.shape
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    p_C = np.stack(
        [
            (u - info.center_x()) / info.focal_x() * depth,
            (v - info.center_y()) / info.focal_y() * depth,
            depth,
        ],
        axis=-1,
    )
    with np.errstate(invalid="ignore", divide="ignore"):
        normal = np.cross(np.gradient(p_C, axis=1), np.gradient(p_C, axis=0))
        cos = np.abs(np.sum(normal * p_C, axis=-1))
        cos /= np.linalg.norm(normal, axis=-1) * np.linalg.norm(p_C, axis=-1)
        return np.arccos(np.clip(cos, 0.0, 1.0))


class DepthNoise(LeafSystem):
    """Adds depth-dependent Gaussian noise and grazing-angle dropout to a depth image.

    Dropped pixels read NaN (no return). The noise generator is seeded by the `seed`
    parameter (default `config.seed`, change it per trial with `set_seed`), so the output is
    a deterministic function of the context.

    Input ports:
        depth_image: ideal depth (ImageDepth32F) [m].
    Output ports:
        noisy_depth_image: the measured depth (ImageDepth32F) [m].
    """

    def __init__(self, camera_info: CameraInfo, config: DepthNoiseConfig | None = None):
        super().__init__()
        config = config or DepthNoiseConfig()
        self._info = camera_info
        self._config = config
        model = AbstractValue.Make(ImageDepth32F(camera_info.width(), camera_info.height()))
        self.depth_image_input = self.DeclareAbstractInputPort("depth_image", model)
        self._seed_index = self.DeclareAbstractParameter(AbstractValue.Make(int(config.seed)))
        self.noisy_depth_image_output = self.DeclareAbstractOutputPort(
            "noisy_depth_image", lambda: model.Clone(), self._calc_noisy_depth
        )

    def set_seed(self, context: Context, seed: int) -> None:
        """Sets the noise seed in this system's context."""
        context.get_mutable_abstract_parameter(self._seed_index).set_value(int(seed))

    def _calc_noisy_depth(self, context: Context, output: AbstractValue) -> None:
        depth = self.depth_image_input.Eval(context).data[:, :, 0]
        rng = np.random.default_rng(context.get_abstract_parameter(self._seed_index).get_value())
        finite = np.isfinite(depth)
        noise = self._config.std(np.where(finite, depth, 0.0)) * rng.standard_normal(depth.shape)
        noisy = depth + noise
        # NaN angles (no surface estimate, next to a pixel without return) drop out too.
        grazing = ~(grazing_angles(depth, self._info) <= np.deg2rad(self._config.grazing_angle_deg))
        noisy[finite & grazing] = np.nan
        image = output.get_mutable_value()
        image.mutable_data[:, :, 0] = noisy.astype(np.float32)


class PerceptionScene(NamedTuple):
    """The scene diagram and the handles needed to pose the object and seed the noise.

    Exported ports of `diagram`: `depth_image` (noisy ImageDepth32F), `cloud_W` (PointCloud
    in the world frame, non-finite points where the camera has no return) and `X_WC`
    (RigidTransform of the camera).
    """

    diagram: Diagram
    plant: MultibodyPlant
    object_body: RigidBody
    depth_noise: DepthNoise

    def set_object_pose(self, root_context: Context, X_WO: RigidTransform) -> None:
        plant_context = self.plant.GetMyMutableContextFromRoot(root_context)
        self.plant.SetFreeBodyPose(plant_context, self.object_body, X_WO)

    def set_noise_seed(self, root_context: Context, seed: int) -> None:
        self.depth_noise.set_seed(self.depth_noise.GetMyMutableContextFromRoot(root_context), seed)


def MakePerceptionScene(
    object_name: str, X_WO: RigidTransform, camera_config: CameraConfig | None = None
) -> PerceptionScene:
    """Builds table + free object + SceneGraph + depth camera + noise + point cloud.

    The object is a free body whose default pose is X_WO (nothing integrates the plant; set
    another pose in a context with `PerceptionScene.set_object_pose`).

    Args:
        object_name: A registered object (see `drake_dex.objects.OBJECTS`).
        X_WO: Default object pose in the world; the table top is the plane z = 0.
        camera_config: The camera.

    Returns:
        The scene (diagram with ports `depth_image`, `cloud_W`, `X_WC`, and handles).
    """
    camera_config = camera_config or CameraConfig()
    spec = get_object(object_name)
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
    parser = Parser(plant)
    ConfigureParser(parser)
    (table,) = parser.AddModels(url=TABLE_URL)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("table_top", table))
    instance = add_object(parser, spec)
    object_body = plant.GetBodyByName("object", instance)
    plant.Finalize()
    plant.SetDefaultFloatingBaseBodyPose(object_body, X_WO)
    scene_graph.AddRenderer(RENDERER_NAME, MakeRenderEngineVtk(RenderEngineVtkParams()))

    info = camera_config.camera_info()
    camera = builder.AddNamedSystem(
        "camera",
        RgbdSensor(
            plant.GetBodyFrameIdOrThrow(plant.world_body().index()),
            camera_config.X_WC,
            camera_config.depth_camera(),
        ),
    )
    builder.Connect(scene_graph.get_query_output_port(), camera.query_object_input_port())
    depth_noise = builder.AddNamedSystem("depth_noise", DepthNoise(info, camera_config.noise))
    builder.Connect(camera.depth_image_32F_output_port(), depth_noise.depth_image_input)
    to_cloud = builder.AddNamedSystem(
        "depth_to_cloud", DepthImageToPointCloud(info, PixelType.kDepth32F, 1.0, BaseField.kXYZs)
    )
    builder.Connect(depth_noise.noisy_depth_image_output, to_cloud.depth_image_input_port())
    builder.Connect(camera.body_pose_in_world_output_port(), to_cloud.camera_pose_input_port())
    builder.ExportOutput(depth_noise.noisy_depth_image_output, "depth_image")
    builder.ExportOutput(to_cloud.point_cloud_output_port(), "cloud_W")
    builder.ExportOutput(camera.body_pose_in_world_output_port(), "X_WC")
    diagram = builder.Build()
    diagram.set_name(f"perception_scene_{object_name}")
    return PerceptionScene(diagram, plant, object_body, depth_noise)
