"""Model-to-cloud registration: FPFH features + RANSAC for the global pose, then ICP.

The observed cloud is a partial view, so the observed points are registered onto the full
model (source = observation, target = model) and every pose is judged by three numbers:

- fitness: the fraction of the observed points within `icp_distance` of the model surface
  (a wrong object or a wrong pose leaves observed points unexplained);
- coverage: the fraction of the model points the camera should see at that pose (facing it,
  not self-occluded, above the cropped table band) that have an observed point nearby (a
  partial view fits many poses of the model; the wrong ones show model surface where the
  camera saw nothing);
- penetration: how deep the model would sink into the table.

Open3D's RANSAC stops soon after its first hypothesis with a good inlier fraction, and on a
partial view many wrong poses have one. So RANSAC only seeds a local search: every hypothesis
is polished (the model shifted so that the centroid of what the camera would see matches the
observed centroid, lifted out of the table, then a short ICP; twice), and the best one is
turned by every candidate rotation (the octahedral group, which partial views of compounds
of axis-aligned primitives confuse, and steps of `turn_step_deg` about the main axes, modulo
the object's own symmetry), each polished again; while that finds a better pose, the new best
is turned again (up to `turn_rounds`); the best of all gets the final ICP.
"""

import functools
import time
from dataclasses import dataclass

import numpy as np
import open3d as o3d
import trimesh
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RotationMatrix
from scipy.spatial import cKDTree

from drake_dex.perception.symmetry import (
    candidate_rotations,
    distinct_modulo_symmetry,
    principal_axes,
    symmetry_group,
)

reg = o3d.pipelines.registration


@dataclass
class RegistrationConfig:
    """Parameters of the global (FPFH + RANSAC) and local (ICP) registration and its checks."""

    voxel_size: float = 0.004  # [m] both clouds are down-sampled to this for the features
    normal_radius: float = 0.01  # [m] neighbourhood of the observed normals
    feature_radius: float = 0.02  # [m] neighbourhood of the FPFH features
    max_neighbors: int = 50  # cap of the neighbourhoods above
    model_samples: int = 20000  # surface samples of the model before down-sampling
    # Mutual feature matches; on a partial view they are often too few and Open3D then falls
    # back to all matches (its warning about that is silenced).
    ransac_mutual_filter: bool = True
    ransac_distance: float = 0.006  # [m] inlier distance of a RANSAC hypothesis
    ransac_edge_ratio: float = 0.9  # edge length checker: similar triangle edges
    # Open3D's RANSAC stops soon after its first hypothesis with a good inlier fraction, and
    # on a partial view wrong ones have that too: the turns below do the rest of the search.
    ransac_max_iterations: int = 5000
    ransac_confidence: float = 0.999
    ransac_restarts: int = 2  # independent RANSAC runs (seeds seed, seed + 1, ...)
    turn_step_deg: float = 30.0  # finer turns about the main axes (360: octahedral turns only)
    turn_rounds: int = 2  # turn the best again while turning it finds a better one
    turn_min_gain: float = 0.01  # a better one: fitness x coverage higher by this much
    search_voxel_size: float = 0.007  # [m] resolution of the ICP and scoring of hypotheses
    search_icp_distance: float = 0.01  # [m] ICP correspondence distance, per hypothesis
    search_icp_iterations: int = 15
    icp_distance: float = 0.005  # [m] final ICP correspondence distance; fitness radius
    icp_voxel_size: float = 0.003  # [m] resolution of both clouds in the final ICP
    icp_iterations: int = 30
    normal_agreement_deg: float = 60.0  # an inlier's normal is this close to the surface's
    visible_angle_deg: float = 60.0  # model points seen more obliquely may be missing
    table_margin: float = 0.008  # [m] model points this close to the table may be cropped
    coverage_distance: float = 0.005  # [m] a visible model point needs an observation this close
    min_points: int = 50  # fewer observed points: no estimate
    min_fitness: float = 0.92  # fraction of the observed points the model must explain
    max_rmse: float = 0.0025  # [m] RMS distance of those points to the model surface
    min_coverage: float = 0.85  # fraction of the visible model points that must be observed
    max_penetration: float = 0.005  # [m] deepest model point below the table
    seed: int = 0  # seeds the model sampling and Open3D's RANSAC

    def __post_init__(self) -> None:
        positive = (
            "voxel_size",
            "normal_radius",
            "feature_radius",
            "ransac_distance",
            "search_voxel_size",
            "search_icp_distance",
            "icp_distance",
            "icp_voxel_size",
            "coverage_distance",
            "max_rmse",
            "max_penetration",
        )
        for name in positive:
            if not (np.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise ValueError(f"registration {name}={getattr(self, name)} must be positive")
        if self.ransac_restarts < 1:
            raise ValueError(f"registration ransac_restarts={self.ransac_restarts} must be >= 1")
        for name in ("min_fitness", "min_coverage"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"registration {name}={getattr(self, name)} must be in [0, 1]")


@dataclass
class RegistrationResult:
    """An estimate X_WO_hat with its quality; `status` False means do not use the pose."""

    X_WO_hat: RigidTransform
    fitness: float  # fraction of observed points near the model surface, normals agreeing
    inlier_rmse: float  # [m] RMS surface distance of those points
    coverage: float  # fraction of the visible model points with an observation nearby
    penetration: float  # [m] depth of the deepest model point below the table
    status: bool
    reason: str  # why the estimate failed ("" when it is good)
    wall_s: float = 0.0  # [s] time spent in `register`


class ModelCloud:
    """An object's model in its frame O: surface samples, FPFH features, mesh for ray casts.

    Built once per object and configuration: the features at `voxel_size` for RANSAC, a
    sparse cloud for the search, a dense one for the final ICP and checks, and the turns the
    search tries (see the module docstring).
    """

    def __init__(self, mesh: trimesh.Trimesh, config: RegistrationConfig | None = None):
        config = config or RegistrationConfig()
        rng = np.random.default_rng(config.seed)
        points, faces = trimesh.sample.sample_surface(mesh, config.model_samples, seed=rng)
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
        cloud.normals = o3d.utility.Vector3dVector(np.asarray(mesh.face_normals)[faces])
        self.dense = _down_sample(cloud, config.icp_voxel_size)
        self.coarse = _down_sample(cloud, config.voxel_size)
        self.sparse = _down_sample(cloud, config.search_voxel_size)
        self.features = _fpfh(self.coarse, config)
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(
            o3d.core.Tensor(np.asarray(mesh.vertices, dtype=np.float32)),
            o3d.core.Tensor(np.asarray(mesh.faces, dtype=np.uint32)),
        )
        self.turns = distinct_modulo_symmetry(
            _turn_candidates(mesh, config.turn_step_deg), symmetry_group(mesh)
        )[1:]


def _turn_candidates(mesh: trimesh.Trimesh, step_deg: float) -> list[np.ndarray]:
    """The octahedral group, then turns by multiples of `step_deg` about the main axes."""
    axes = [*np.eye(3), *principal_axes(mesh).T]
    angles = np.deg2rad(np.arange(step_deg, 360.0 - 1e-6, step_deg))
    turns = [RotationMatrix(AngleAxis(a, axis)).matrix() for axis in axes for a in angles]
    return candidate_rotations(mesh) + turns


def _down_sample(cloud: o3d.geometry.PointCloud, voxel_size: float) -> o3d.geometry.PointCloud:
    down = cloud.voxel_down_sample(voxel_size)
    down.normalize_normals()
    return down


def _fpfh(cloud: o3d.geometry.PointCloud, config: RegistrationConfig) -> reg.Feature:
    search = o3d.geometry.KDTreeSearchParamHybrid(config.feature_radius, config.max_neighbors)
    return reg.compute_fpfh_feature(cloud, search)


def observed_cloud(
    points: np.ndarray, normals: np.ndarray, voxel_size: float, config: RegistrationConfig
) -> o3d.geometry.PointCloud:
    """Down-samples and re-estimates the normals at `normal_radius`, keeping the given signs."""
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    cloud.normals = o3d.utility.Vector3dVector(normals)
    down = cloud.voxel_down_sample(voxel_size)
    reference = np.asarray(down.normals).copy()
    search = o3d.geometry.KDTreeSearchParamHybrid(config.normal_radius, config.max_neighbors)
    down.estimate_normals(search)
    estimated = np.asarray(down.normals)
    estimated[np.sum(estimated * reference, axis=1) < 0] *= -1
    return down


@dataclass
class _Score:
    T_OW: np.ndarray  # the pose hypothesis: maps observed points (W) into the model frame O
    fitness: float
    rmse: float
    coverage: float
    penetration: float

    def failure(self, config: RegistrationConfig) -> str:
        """The first acceptance check this pose fails ("" if it passes them all)."""
        if self.fitness < config.min_fitness:
            return f"fitness {self.fitness:.3f} < min_fitness={config.min_fitness}"
        if self.rmse > config.max_rmse:
            return f"inlier_rmse {1e3 * self.rmse:.2f} mm > max_rmse={1e3 * config.max_rmse:.2f} mm"
        if self.coverage < config.min_coverage:
            return f"coverage {self.coverage:.3f} < min_coverage={config.min_coverage}"
        if self.penetration > config.max_penetration:
            return (
                f"table penetration {1e3 * self.penetration:.1f} mm > "
                f"max_penetration={1e3 * config.max_penetration:.1f} mm"
            )
        return ""

    def rank(self, config: RegistrationConfig) -> tuple[bool, float, float]:
        """Sort key of hypotheses: not in the table, then fitness x coverage, then RMSE."""
        plausible = self.penetration <= config.max_penetration
        return (plausible, self.fitness * self.coverage, -self.rmse)


class _Scorer:
    """Judges pose hypotheses of one model against one observation (see module docstring)."""

    def __init__(
        self,
        model: ModelCloud,
        model_cloud: o3d.geometry.PointCloud,
        observed: o3d.geometry.PointCloud,
        config: RegistrationConfig,
        p_WC: np.ndarray | None,
        table_height: float | None,
    ):
        self._scene = model.scene
        self._p_OP = np.asarray(model_cloud.points)  # model points P
        self._n_OP = np.asarray(model_cloud.normals)
        self._p_WQ = np.asarray(observed.points)  # observed points Q
        self._n_WQ = np.asarray(observed.normals)
        self._cos_normal = np.cos(np.deg2rad(config.normal_agreement_deg))
        self._tree_W = cKDTree(self._p_WQ)
        self._config = config
        self._p_WC = p_WC
        self._table_height = table_height

    def __call__(self, T_OW: np.ndarray) -> _Score:
        config = self._config
        R_OW, p_OW = T_OW[:3, :3], T_OW[:3, 3]
        p_OQ = self._p_WQ @ R_OW.T + p_OW
        closest = self._scene.compute_closest_points(o3d.core.Tensor(p_OQ.astype(np.float32)))
        distance = np.linalg.norm(closest["points"].numpy() - p_OQ, axis=1)
        agree = np.sum((self._n_WQ @ R_OW.T) * closest["primitive_normals"].numpy(), axis=1)
        inliers = (distance <= config.icp_distance) & (agree >= self._cos_normal)
        fitness = float(np.mean(inliers))
        rmse = float(np.sqrt(np.mean(distance[inliers] ** 2))) if inliers.any() else np.inf
        p_WP = (self._p_OP - p_OW) @ R_OW  # R_WO = R_OW^T
        penetration = 0.0
        if self._table_height is not None:
            penetration = max(0.0, float(self._table_height - p_WP[:, 2].min()))
        coverage = 1.0
        if self._p_WC is not None:
            visible = self._visible(R_OW, p_OW, p_WP)
            near, _ = self._tree_W.query(
                p_WP[visible], distance_upper_bound=config.coverage_distance
            )
            coverage = float(np.mean(np.isfinite(near))) if visible.any() else 0.0
        return _Score(T_OW, fitness, rmse, coverage, penetration)

    def recenter(self, T_OW: np.ndarray) -> np.ndarray:
        """Shifts the model so that its visible points' centroid is the observed centroid,
        then lifts it out of the table.

        A hypothesis with the right orientation can sit centimetres off along a face, out of
        ICP's reach; the centroid of what the camera would see fixes that.
        """
        if self._p_WC is None:
            return T_OW
        R_OW, p_OW = T_OW[:3, :3], T_OW[:3, 3]
        p_WP = (self._p_OP - p_OW) @ R_OW
        visible = self._visible(R_OW, p_OW, p_WP)
        if not visible.any():
            return T_OW
        shift_W = self._p_WQ.mean(axis=0) - p_WP[visible].mean(axis=0)
        if self._table_height is not None:
            shift_W[2] = max(shift_W[2], self._table_height - p_WP[:, 2].min())
        T = T_OW.copy()
        T[:3, 3] -= R_OW @ shift_W
        return T

    def _visible(self, R_OW: np.ndarray, p_OW: np.ndarray, p_WP: np.ndarray) -> np.ndarray:
        """Which model points the camera should see: facing it, unoccluded, above the table."""
        config = self._config
        p_OC = R_OW @ self._p_WC + p_OW
        ray = self._p_OP - p_OC
        length = np.linalg.norm(ray, axis=1)
        cos_max = np.cos(np.deg2rad(config.visible_angle_deg))
        visible = -np.sum(ray * self._n_OP, axis=1) > cos_max * length
        if self._table_height is not None:
            visible &= p_WP[:, 2] > self._table_height + config.table_margin
        if visible.any():
            origins = np.broadcast_to(p_OC, (visible.sum(), 3))
            rays = np.hstack([origins, ray[visible] / length[visible, None]]).astype(np.float32)
            hit = self._scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()
            visible[visible] = hit >= length[visible] - 0.5 * config.coverage_distance
        return visible


def _turned(T_OW: np.ndarray, R: np.ndarray, p_OQ_mean: np.ndarray) -> np.ndarray:
    """The hypothesis with the model turned by R about the observed centroid (in O)."""
    X_turn = np.eye(4)
    X_turn[:3, :3] = R.T
    X_turn[:3, 3] = p_OQ_mean - R.T @ p_OQ_mean
    return X_turn @ T_OW


def _result(start: float, reason: str, score: _Score | None = None) -> RegistrationResult:
    wall_s = time.perf_counter() - start
    if score is None:
        return RegistrationResult(RigidTransform(), 0.0, np.inf, 0.0, 0.0, False, reason, wall_s)
    X_WO_hat = RigidTransform(np.linalg.inv(score.T_OW))
    return RegistrationResult(
        X_WO_hat,
        score.fitness,
        score.rmse,
        score.coverage,
        score.penetration,
        not reason,
        reason,
        wall_s,
    )


def register(
    model: ModelCloud,
    points_W: np.ndarray,
    normals_W: np.ndarray,
    config: RegistrationConfig | None = None,
    *,
    p_WC: np.ndarray | None = None,
    table_height: float | None = None,
) -> RegistrationResult:
    """Estimates the object pose X_WO from its observed points.

    Args:
        model: The object's model (`ModelCloud(mesh, config)`, same config).
        points_W: Observed object points (N x 3) in the world frame.
        normals_W: Their normals (N x 3), turned toward the camera (outward).
        config: Registration parameters and acceptance checks.
        p_WC: Camera position; enables the coverage check (else coverage reads 1).
        table_height: World z of the table top the object rests on; enables the
            penetration check and drops the cropped band above it from the coverage.

    Returns:
        The estimate; `status` is False, with the reason, for too few points or a pose
        that fails the fitness, RMSE, coverage or penetration check.
    """
    config = config or RegistrationConfig()
    start = time.perf_counter()
    if len(points_W) < config.min_points:
        return _result(start, f"too few points: {len(points_W)} < min_points={config.min_points}")
    coarse = observed_cloud(points_W, normals_W, config.voxel_size, config)
    sparse = observed_cloud(points_W, normals_W, config.search_voxel_size, config)
    dense = observed_cloud(points_W, normals_W, config.icp_voxel_size, config)
    features = _fpfh(coarse, config)
    search = _Scorer(model, model.sparse, sparse, config, p_WC, table_height)
    rank = functools.partial(_Score.rank, config=config)

    def polish(T_OW: np.ndarray) -> _Score:
        # Twice: ICP alone can settle with the observed top face on the model's bottom face,
        # and the second recentering drops the model back into the observation.
        for _ in range(2):
            T_OW = reg.registration_icp(
                sparse,
                model.sparse,
                config.search_icp_distance,
                search.recenter(T_OW),
                reg.TransformationEstimationPointToPlane(),
                reg.ICPConvergenceCriteria(max_iteration=config.search_icp_iterations),
            ).transformation
        return search(T_OW)

    checkers = [
        reg.CorrespondenceCheckerBasedOnEdgeLength(config.ransac_edge_ratio),
        reg.CorrespondenceCheckerBasedOnDistance(config.ransac_distance),
    ]
    criteria = reg.RANSACConvergenceCriteria(config.ransac_max_iterations, config.ransac_confidence)
    hypotheses = []
    for restart in range(config.ransac_restarts):
        o3d.utility.random.seed(config.seed + restart)
        with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
            ransac = reg.registration_ransac_based_on_feature_matching(
                coarse,
                model.coarse,
                features,
                model.features,
                config.ransac_mutual_filter,
                config.ransac_distance,
                reg.TransformationEstimationPointToPoint(False),
                3,
                checkers,
                criteria,
            )
        hypotheses.append(polish(ransac.transformation))
    best = max(hypotheses, key=rank)
    p_WQ_mean = np.asarray(sparse.points).mean(axis=0)
    for _ in range(config.turn_rounds):
        p_OQ_mean = best.T_OW[:3, :3] @ p_WQ_mean + best.T_OW[:3, 3]
        turned = [polish(_turned(best.T_OW, R, p_OQ_mean)) for R in model.turns]
        better = max(turned, key=rank, default=best)
        if rank(better) <= rank(best):
            break
        settled = rank(better)[:2] <= (rank(best)[0], rank(best)[1] + config.turn_min_gain)
        best = better
        if settled:  # the same pose, polished a little further: no new basin to turn from
            break
    coarse_fit = reg.registration_icp(
        coarse,
        model.coarse,
        config.search_icp_distance,
        best.T_OW,
        reg.TransformationEstimationPointToPlane(),
        reg.ICPConvergenceCriteria(max_iteration=config.icp_iterations),
    )
    fine = reg.registration_icp(
        dense,
        model.dense,
        config.icp_distance,
        coarse_fit.transformation,
        reg.TransformationEstimationPointToPlane(),
        reg.ICPConvergenceCriteria(max_iteration=config.icp_iterations),
    )
    final = _Scorer(model, model.dense, dense, config, p_WC, table_height)(fine.transformation)
    return _result(start, final.failure(config), final)
