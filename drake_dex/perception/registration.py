"""Model-to-cloud registration: FPFH features + RANSAC for the global pose, then ICP.

The observed cloud is a partial view, so the observed points are registered onto the full
model (source = observation, target = model): the ICP fitness is then the fraction of the
observed points the model explains, near 1 for the right object at the right pose whatever
the view, and the check that rejects a wrong model or a wrong pose.
"""

import time
from dataclasses import dataclass

import numpy as np
import open3d as o3d
import trimesh
from pydrake.math import RigidTransform

reg = o3d.pipelines.registration


@dataclass
class RegistrationConfig:
    """Parameters of the global (FPFH + RANSAC) and local (ICP) registration and its checks."""

    voxel_size: float = 0.004  # [m] both clouds are down-sampled to this for the features
    normal_radius: float = 0.01  # [m] neighbourhood of the observed normals
    feature_radius: float = 0.02  # [m] neighbourhood of the FPFH features
    max_neighbors: int = 50  # cap of the neighbourhoods above
    model_samples: int = 20000  # surface samples of the model before down-sampling
    ransac_distance: float = 0.006  # [m] inlier distance of a RANSAC hypothesis
    ransac_edge_ratio: float = 0.9  # edge length checker: similar triangle edges
    ransac_max_iterations: int = 100000
    ransac_confidence: float = 0.999
    ransac_restarts: int = 3  # independent RANSAC runs; the best ICP fitness wins
    icp_distance: float = 0.005  # [m] ICP correspondence distance (also the fitness radius)
    icp_voxel_size: float = 0.002  # [m] resolution of both clouds during ICP
    icp_iterations: int = 30
    min_points: int = 50  # fewer observed points: no estimate
    min_fitness: float = 0.85  # fraction of the observed points the model must explain
    max_rmse: float = 0.003  # [m] largest RMS distance of those points to the model
    seed: int = 0  # seeds the model sampling and Open3D's RANSAC

    def __post_init__(self) -> None:
        for name in ("voxel_size", "normal_radius", "feature_radius", "ransac_distance", "icp_distance", "icp_voxel_size", "max_rmse"):
            if not (np.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise ValueError(f"registration {name}={getattr(self, name)} must be positive")
        if self.ransac_restarts < 1:
            raise ValueError(f"registration ransac_restarts={self.ransac_restarts} must be >= 1")
        if not 0.0 <= self.min_fitness <= 1.0:
            raise ValueError(f"registration min_fitness={self.min_fitness} must be in [0, 1]")


@dataclass
class RegistrationResult:
    """An estimate X_WO_hat with its quality; `status` False means do not use the pose."""

    X_WO_hat: RigidTransform
    fitness: float  # fraction of observed points within icp_distance of the model
    inlier_rmse: float  # [m] RMS distance of those points
    status: bool
    reason: str  # why the estimate failed ("" when it is good)
    wall_s: float = 0.0  # [s] time spent in `register`


class ModelCloud:
    """The model's surface samples, normals and FPFH features in the object frame O.

    Built once per object: the features at `voxel_size` for RANSAC and a denser cloud at
    `icp_voxel_size` for ICP and the fitness.
    """

    def __init__(self, mesh: trimesh.Trimesh, config: RegistrationConfig = RegistrationConfig()):
        rng = np.random.default_rng(config.seed)
        points, faces = trimesh.sample.sample_surface(mesh, config.model_samples, seed=rng)
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
        cloud.normals = o3d.utility.Vector3dVector(np.asarray(mesh.face_normals)[faces])
        self.dense = _down_sample(cloud, config.icp_voxel_size)
        self.coarse = _down_sample(cloud, config.voxel_size)
        self.features = _fpfh(self.coarse, config)


def _down_sample(cloud: o3d.geometry.PointCloud, voxel_size: float) -> o3d.geometry.PointCloud:
    down = cloud.voxel_down_sample(voxel_size)
    down.normalize_normals()
    return down


def _fpfh(cloud: o3d.geometry.PointCloud, config: RegistrationConfig) -> reg.Feature:
    search = o3d.geometry.KDTreeSearchParamHybrid(config.feature_radius, config.max_neighbors)
    return reg.compute_fpfh_feature(cloud, search)


def _observed_cloud(points: np.ndarray, normals: np.ndarray, voxel_size: float, config: RegistrationConfig) -> o3d.geometry.PointCloud:
    """Down-samples and re-estimates the normals, keeping the sign of the given ones."""
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    cloud.normals = o3d.utility.Vector3dVector(normals)
    down = cloud.voxel_down_sample(voxel_size)
    reference = np.asarray(down.normals).copy()
    down.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(config.normal_radius, config.max_neighbors))
    estimated = np.asarray(down.normals)
    estimated[np.sum(estimated * reference, axis=1) < 0] *= -1
    return down


def _failed(reason: str, start: float, fitness: float = 0.0, rmse: float = np.inf, X_WO_hat: RigidTransform | None = None) -> RegistrationResult:
    return RegistrationResult(X_WO_hat or RigidTransform(), fitness, rmse, False, reason, time.perf_counter() - start)


def register(
    model: ModelCloud,
    points_W: np.ndarray,
    normals_W: np.ndarray,
    config: RegistrationConfig = RegistrationConfig(),
) -> RegistrationResult:
    """Estimates the object pose X_WO from its observed points.

    Args:
        model: The object's model cloud (`ModelCloud(mesh, config)`, same config).
        points_W: Observed object points (N x 3) in the world frame.
        normals_W: Their normals (N x 3), turned toward the camera (outward).
        config: Registration parameters and acceptance checks.

    Returns:
        The estimate; `status` is False (with the reason) for too few points or a fit that
        fails the fitness or RMSE check.
    """
    start = time.perf_counter()
    if len(points_W) < config.min_points:
        return _failed(f"too few points: {len(points_W)} < min_points={config.min_points}", start)
    coarse = _observed_cloud(points_W, normals_W, config.voxel_size, config)
    dense = _observed_cloud(points_W, normals_W, config.icp_voxel_size, config)
    features = _fpfh(coarse, config)
    mutual = reg.CorrespondenceCheckerBasedOnEdgeLength(config.ransac_edge_ratio)
    distance = reg.CorrespondenceCheckerBasedOnDistance(config.ransac_distance)
    criteria = reg.RANSACConvergenceCriteria(config.ransac_max_iterations, config.ransac_confidence)
    icp_criteria = reg.ICPConvergenceCriteria(max_iteration=config.icp_iterations)
    best = None
    for restart in range(config.ransac_restarts):
        o3d.utility.random.seed(config.seed + restart)
        coarse_fit = reg.registration_ransac_based_on_feature_matching(
            coarse, model.coarse, features, model.features, True, config.ransac_distance,
            reg.TransformationEstimationPointToPoint(False), 3, [mutual, distance], criteria,
        )
        fine_fit = reg.registration_icp(
            dense, model.dense, config.icp_distance, coarse_fit.transformation,
            reg.TransformationEstimationPointToPlane(), icp_criteria,
        )
        if best is None or (fine_fit.fitness, -fine_fit.inlier_rmse) > (best.fitness, -best.inlier_rmse):
            best = fine_fit
    X_WO_hat = RigidTransform(np.linalg.inv(best.transformation))
    fitness, rmse = float(best.fitness), float(best.inlier_rmse)
    if fitness < config.min_fitness:
        return _failed(f"fitness {fitness:.3f} < min_fitness={config.min_fitness}", start, fitness, rmse, X_WO_hat)
    if rmse > config.max_rmse:
        return _failed(f"inlier_rmse {rmse * 1e3:.2f} mm > max_rmse={config.max_rmse * 1e3:.2f} mm", start, fitness, rmse, X_WO_hat)
    return RegistrationResult(X_WO_hat, fitness, rmse, True, "", time.perf_counter() - start)
