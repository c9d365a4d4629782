"""From the camera's cloud to the object's points: crop the table and the background, cluster.

The table top is the known plane z = `table_height` in the world (the camera is calibrated),
so it is removed by height; the background by a workspace box; stray returns by keeping the
largest DBSCAN cluster (and the sizeable clusters right next to it). Normals are estimated on
the object's points and turned toward the camera, which is what registration needs to compare
them with the outward model normals.
"""

from dataclasses import dataclass, field

import numpy as np
import open3d as o3d
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.perception import BaseField, Fields, PointCloud
from pydrake.systems.framework import Context, LeafSystem
from scipy.spatial import cKDTree


@dataclass
class CropConfig:
    """Where the object can be and how its points are separated from the rest."""

    table_height: float = 0.0  # [m] world z of the table top
    table_margin: float = 0.006  # [m] points at or below table_height + margin are the table
    workspace_min_W: list[float] = field(default_factory=lambda: [-0.3, -0.3, 0.0])  # [m]
    workspace_max_W: list[float] = field(default_factory=lambda: [0.3, 0.3, 0.4])  # [m]
    voxel_size: float = 0.003  # [m] thins the returns (~1 mm apart) before clustering (0: off)
    cluster_eps: float = 0.008  # [m] DBSCAN neighbour distance
    cluster_min_points: int = 5  # DBSCAN core point neighbours
    # Besides the largest cluster, clusters of at least min_cluster_size points within
    # cluster_join_distance of it are kept: one object can appear in pieces (a mug's handle
    # cut off by the dropout along its silhouette, disjoint parts).
    min_cluster_size: int = 10
    cluster_join_distance: float = 0.03  # [m]
    normal_radius: float = 0.008  # [m] neighbourhood of the normal estimate
    normal_max_neighbors: int = 30

    def __post_init__(self) -> None:
        if np.any(np.asarray(self.workspace_min_W) >= np.asarray(self.workspace_max_W)):
            raise ValueError(
                f"workspace box {self.workspace_min_W} .. {self.workspace_max_W} is empty"
            )
        for name in ("table_margin", "voxel_size"):
            if getattr(self, name) < 0:
                raise ValueError(f"crop {name}={getattr(self, name)} must be >= 0")
        for name in ("cluster_eps", "normal_radius"):
            if getattr(self, name) <= 0:
                raise ValueError(f"crop {name}={getattr(self, name)} must be positive")


def crop_object_points(cloud_W: np.ndarray, config: CropConfig | None = None) -> np.ndarray:
    """The object's points of a camera cloud: no table, no background, no stray returns.

    Args:
        cloud_W: Points (N x 3) in the world frame; non-finite rows (no return) are ignored.
        config: The table and workspace.

    Returns:
        The points (M x 3, M may be 0) of the largest cluster above the table and of the
        clusters close to it (see `CropConfig.min_cluster_size`).
    """
    config = config or CropConfig()
    points = np.asarray(cloud_W, dtype=float).reshape(-1, 3)
    lower = np.maximum(
        config.workspace_min_W, [-np.inf, -np.inf, config.table_height + config.table_margin]
    )
    keep = np.all(np.isfinite(points), axis=1)
    keep[keep] = np.all((points[keep] > lower) & (points[keep] < config.workspace_max_W), axis=1)
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points[keep]))
    if config.voxel_size > 0:
        cloud = cloud.voxel_down_sample(config.voxel_size)
    if len(cloud.points) == 0:
        return np.zeros((0, 3))
    labels = np.asarray(cloud.cluster_dbscan(config.cluster_eps, config.cluster_min_points))
    if labels.max() < 0:
        return np.zeros((0, 3))
    points = np.asarray(cloud.points)
    sizes = np.bincount(labels[labels >= 0])
    largest = np.argmax(sizes)
    tree = cKDTree(points[labels == largest])
    kept = [largest]
    for label in np.flatnonzero(sizes >= config.min_cluster_size):
        distance, _ = tree.query(points[labels == label])
        if label != largest and distance.min() <= config.cluster_join_distance:
            kept.append(label)
    return points[np.isin(labels, kept)]


def normals_toward(
    points: np.ndarray, viewpoint: np.ndarray, config: CropConfig | None = None
) -> np.ndarray:
    """Unit surface normals (N x 3) of a cloud, each turned to face `viewpoint`."""
    config = config or CropConfig()
    if len(points) == 0:
        return np.zeros((0, 3))
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    cloud.estimate_normals(
        o3d.geometry.KDTreeSearchParamHybrid(config.normal_radius, config.normal_max_neighbors)
    )
    normals = np.asarray(cloud.normals)
    facing_away = np.sum(normals * (viewpoint - points), axis=1) < 0
    normals[facing_away] *= -1
    return normals


def to_drake_cloud(points: np.ndarray, normals: np.ndarray | None = None) -> PointCloud:
    """A Drake PointCloud with xyzs (and normals, when given) from N x 3 arrays."""
    fields = BaseField.kXYZs | BaseField.kNormals if normals is not None else BaseField.kXYZs
    cloud = PointCloud(len(points), Fields(fields))
    cloud.mutable_xyzs()[:] = np.asarray(points, dtype=np.float32).T
    if normals is not None:
        cloud.mutable_normals()[:] = np.asarray(normals, dtype=np.float32).T
    return cloud


class ObjectCloudCropper(LeafSystem):
    """Crops the object's points from the camera cloud and gives them normals.

    Input ports:
        cloud_W: the camera's PointCloud in the world frame.
        X_WC: the camera pose (RigidTransform); normals are turned toward its origin.
    Output ports:
        object_cloud_W: the object's PointCloud (xyzs and normals) in the world frame.
    """

    def __init__(self, config: CropConfig | None = None):
        super().__init__()
        self._config = config or CropConfig()
        self.cloud_W_input = self.DeclareAbstractInputPort(
            "cloud_W", AbstractValue.Make(PointCloud())
        )
        self.X_WC_input = self.DeclareAbstractInputPort(
            "X_WC", AbstractValue.Make(RigidTransform())
        )
        self.object_cloud_W_output = self.DeclareAbstractOutputPort(
            "object_cloud_W",
            lambda: AbstractValue.Make(PointCloud(0, Fields(BaseField.kXYZs | BaseField.kNormals))),
            self._calc_object_cloud,
        )

    def _calc_object_cloud(self, context: Context, output: AbstractValue) -> None:
        points = crop_object_points(self.cloud_W_input.Eval(context).xyzs().T, self._config)
        p_WC = self.X_WC_input.Eval(context).translation()
        output.set_value(to_drake_cloud(points, normals_toward(points, p_WC, self._config)))
