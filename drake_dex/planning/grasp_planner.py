"""Analytical grasp planner, hand pointing downwards (the paper's section II-A).

For each candidate: sample a hand pose above the object as it rests on the table (a stable
resting pose of the object, a random hand yaw, small tilt, offsets and palm gap), close the
fingers along straight joint-space paths to first contact, refine with Drake's
InverseKinematics (fingertips on the surface, non-penetration by a minimum-distance
constraint, joint limits, the distal-middle coupling) toward a higher torque-budget quality,
and keep the candidate when it is force closure, robust to pose noise, and far enough (in
pose and joint space) from those already kept.
"""

from dataclasses import dataclass, field

import numpy as np
import trimesh
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.solvers import SnoptSolver, Solve, SolverOptions

from drake_dex.geometry import uniform_rotations
from drake_dex.hold import combined_friction
from drake_dex.modelgen.hand import FINGER_NAMES
from drake_dex.objects import ObjectSpec
from drake_dex.planning.closing import (
    Q_CLOSED,
    Q_OPEN,
    FingerCloser,
    set_hand_positions,
    set_object_pose,
)
from drake_dex.planning.grasp import Grasp
from drake_dex.planning.grasp_contacts import GraspContactExtractor
from drake_dex.planning.grasp_quality import (
    DirectionSearch,
    GraspContacts,
    robust_quality,
    torque_budget_quality,
)
from drake_dex.systems.hand_station import HandStationConfig, MakeHandStation, ObjectConfig

PALM_TOP_Z_H = 0.10  # the palm box's top face in the hand frame [m]
GRASP_CENTER_H = np.array([0.0, -0.005, 0.0])  # between thumb and fingers, in x-y of H


@dataclass
class GraspPlannerConfig:
    """Sampling, refinement and selection settings of the analytical planner."""

    seed: int = 0
    squeeze: float = 0.2  # [rad] beyond contact: Kp * 0.2 = 1 Nm, the full torque budget
    palm_gap: list[float] = field(
        default_factory=lambda: [0.005, 0.08]
    )  # object to palm distance range [m]
    # Object centre range in the palm plane [m]: the thumb opposes fingers 2 and 3 along
    # H x; finger 1 closes the -y side, so long objects reach out toward +y.
    x_range: list[float] = field(default_factory=lambda: [-0.015, 0.015])
    y_range: list[float] = field(default_factory=lambda: [-0.02, 0.08])
    tilt_std: float = 0.1  # [rad] hand tilt from pointing straight down
    narrow_yaw_fraction: float = 0.7  # samples that oppose thumb and fingers across the
    # object's narrowest horizontal width (the rest sample the yaw uniformly)
    narrow_yaw_std: float = 0.35  # [rad] spread around that yaw
    abduction: float = 0.25  # [rad] half-range of the closing path's abduction
    min_fingers: int = 3  # fingers in contact, the thumb among them
    friction: float = 0.9  # hand and object Coulomb coefficient (as in the station)
    torque_limit: float = 1.0  # [Nm] joint torque budget
    refine: bool = True  # InverseKinematics refinement toward higher quality
    refine_iterations: int = 100  # SNOPT major iterations of the refinement
    min_quality: float = 0.05  # [N] lowest quality kept
    sigma_position: float = 0.003  # [m] hand-object pose noise for the robust quality
    sigma_rotation: float = 0.05  # [rad]
    robust_samples: int = 8
    robust_quantile: float = 0.1
    diversity_position: float = 0.01  # [m] kept grasps differ by at least this in X_OH ...
    diversity_rotation: float = 0.15  # [rad] ... or this in rotation ...
    diversity_joints: float = 0.15  # [rad] ... or this in joint space (max abs)
    directions: int = 600  # wrench directions of the quality search
    fingertips_only: bool = False
    """Precision grasps: only the distal links (fingertips) may touch the object; every other
    hand link keeps `fingertip_clearance` from it (in the refinement, and checked at the end).
    The default closing makes mostly enveloping grasps, the object against the knuckle links,
    which leave the fingers little room to turn it in the hand."""
    fingertip_clearance: float = 0.003  # [m]

    def validate(self) -> None:
        if not 1 <= self.min_fingers <= 4:
            raise ValueError(f"min_fingers={self.min_fingers} must be within 1..4")
        if not (0 < self.palm_gap[0] < self.palm_gap[1]):
            raise ValueError(f"palm_gap={self.palm_gap} must be an increasing positive range")
        if self.fingertip_clearance <= 0:
            raise ValueError(f"fingertip_clearance={self.fingertip_clearance} must be > 0")
        if not (self.friction > 0 and self.torque_limit > 0):
            raise ValueError(
                f"friction={self.friction} and torque_limit={self.torque_limit} must be > 0"
            )


class ObjectTooLargeError(ValueError):
    """The object cannot fit between the hand's fingers."""


def check_object_fits_hand(spec: ObjectSpec) -> None:
    """Rejects objects no grasp of this hand can hold (with the measured sizes in the error)."""
    mesh = spec.mesh()
    if mesh.is_empty or len(mesh.faces) == 0:
        raise ValueError(f"object {spec.name!r} has an empty mesh")
    if not mesh.is_watertight:
        raise ValueError(f"object {spec.name!r} mesh is not watertight")
    extents = np.sort(mesh.extents)
    # The thumb and the fingers open to about 0.16 m apart; fingertips meet below 0.01 m.
    if extents[0] > 0.12:
        raise ObjectTooLargeError(
            f"object {spec.name!r} is too large for the hand: its smallest extent is "
            f"{extents[0]:.3f} m > 0.12 m"
        )
    if extents[-1] < 0.015:
        raise ObjectTooLargeError(
            f"object {spec.name!r} is too small for the hand: its largest extent is "
            f"{extents[-1]:.3f} m < 0.015 m"
        )


class AnalyticalGraspPlanner:
    """Plans candidate grasps `(X_OH, q)` of one object with the hand pointing down."""

    def __init__(self, spec: ObjectSpec, config: GraspPlannerConfig | None = None):
        config = config or GraspPlannerConfig()
        config.validate()
        check_object_fits_hand(spec)
        self.spec = spec
        self.config = config
        station_config = HandStationConfig(
            objects=[ObjectConfig.for_spec(spec, config.friction)],
            hand_friction=config.friction,
        )
        station_config.impedance.torque_limit = config.torque_limit
        self._station, self._handles = MakeHandStation(station_config)
        h = self._handles
        self._plant = h.plant
        self._root = self._station.CreateDefaultContext()
        self._plant_context = self._plant.GetMyMutableContextFromRoot(self._root)
        self.X_WH = self._plant.EvalBodyPoseInWorld(
            self._plant_context, self._plant.GetBodyByName("hand_base", h.hand)
        )
        self._closer = FingerCloser(self._plant, h.scene_graph, h.hand, h.object_bodies)
        self._extractor = GraspContactExtractor(
            self._plant, h.scene_graph, h.hand, h.object_bodies[0], config.torque_limit
        )
        mesh = spec.mesh()
        self._vertices_O = np.asarray(mesh.vertices)
        self._center_O = np.asarray(mesh.center_mass)
        self._length = float(np.max(np.linalg.norm(self._vertices_O - self._center_O, axis=1)))
        self._mu = combined_friction(config.friction, config.friction)
        self._search = DirectionSearch(num_directions=config.directions)
        object_body = self._plant.get_body(h.object_bodies[0])
        self._object_geometries = set(self._plant.GetCollisionGeometriesForBody(object_body))
        hand_bodies = [self._plant.get_body(i) for i in self._plant.GetBodyIndices(h.hand)]
        self._non_tip_geometries = {
            g
            for body in hand_bodies
            if not body.name().endswith("_distal")
            for g in self._plant.GetCollisionGeometriesForBody(body)
        }
        self.refined_count = 0  # refinements that raised the quality (statistics)
        poses, probabilities = trimesh.poses.compute_stable_poses(
            mesh, n_samples=200, threshold=0.01
        )
        if len(poses) == 0:
            # A sphere-like object rests in any orientation: sample them uniformly.
            rotations = uniform_rotations(np.random.default_rng(0), 64)
            poses, probabilities = [np.pad(R, ((0, 1), (0, 1))) for R in rotations], np.ones(64)
        self._rest_poses = [RotationMatrix(np.asarray(T)[:3, :3]) for T in poses]
        self._rest_probabilities = np.asarray(probabilities) / np.sum(probabilities)
        # Per resting pose, the yaw that puts the object's narrowest horizontal width
        # between the thumb and the fingers (along H x, which is world x here).
        yaws = np.linspace(0, np.pi, 36, endpoint=False)
        self._narrow_yaws = []
        for R in self._rest_poses:
            p_W = (R.matrix() @ (self._vertices_O - self._center_O).T).T
            widths = [np.ptp(np.cos(y) * p_W[:, 0] - np.sin(y) * p_W[:, 1]) for y in yaws]
            self._narrow_yaws.append(float(yaws[int(np.argmin(widths))]))

    # --- sampling -------------------------------------------------------------------
    def sample_X_HO(self, rng: np.random.Generator) -> RigidTransform:
        """A hand pose over the resting object, as the object pose in the hand frame."""
        c = self.config
        i = rng.choice(len(self._rest_poses), p=self._rest_probabilities)
        if rng.uniform() < c.narrow_yaw_fraction:
            yaw = self._narrow_yaws[i] + rng.choice([0.0, np.pi]) + rng.normal(0, c.narrow_yaw_std)
        else:
            yaw = rng.uniform(-np.pi, np.pi)
        R_WO = RotationMatrix.MakeZRotation(yaw) @ self._rest_poses[i]
        tilt = RotationMatrix(RollPitchYaw(rng.normal(0, c.tilt_std, size=2).tolist() + [0.0]))
        R_HO = tilt @ RotationMatrix.MakeXRotation(np.pi).inverse() @ R_WO
        # Place the object's palm-side surface at the sampled gap below the palm.
        p_HV = (R_HO.matrix() @ (self._vertices_O - self._center_O).T).T
        gap = rng.uniform(*c.palm_gap)
        p_HOc = np.array([rng.uniform(*c.x_range), rng.uniform(*c.y_range), 0.0])
        p_HOc[2] = PALM_TOP_Z_H + gap - p_HV[:, 2].min()
        p_HO = p_HOc - R_HO.matrix() @ self._center_O
        return RigidTransform(R_HO, p_HO)

    def _closing_path(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        abduction = rng.uniform(-self.config.abduction, self.config.abduction, 4)
        q_open, q_closed = Q_OPEN.copy(), Q_CLOSED.copy()
        q_open[0::3] = abduction
        q_closed[0::3] = abduction
        return q_open, q_closed

    # --- evaluation -----------------------------------------------------------------
    def _set(self, X_HO: RigidTransform, q: np.ndarray) -> None:
        set_object_pose(
            self._plant, self._plant_context, self._handles.object_bodies[0], self.X_WH @ X_HO
        )
        set_hand_positions(self._plant, self._plant_context, self._handles.hand, q)

    def only_fingertips_near_object(self) -> bool:
        """True when no hand link but the distal ones is within `fingertip_clearance` of the
        object, in the current hand and object configuration."""
        query = self._handles.scene_graph.get_query_output_port().Eval(
            self._handles.scene_graph.GetMyContextFromRoot(self._root)
        )
        for pair in query.ComputeSignedDistancePairwiseClosestPoints(
            self.config.fingertip_clearance
        ):
            ids = {pair.id_A, pair.id_B}
            if ids & self._object_geometries and ids & self._non_tip_geometries:
                return False
        return True

    def quality(self, contacts: GraspContacts | None) -> float:
        if contacts is None or contacts.num_contacts < 2:
            return 0.0
        return float(
            torque_budget_quality(
                contacts, self._mu, self._length, self._center_O, search=self._search
            )
        )

    def _robust(self, contacts: GraspContacts, rng: np.random.Generator) -> float:
        c = self.config
        return float(
            robust_quality(
                contacts,
                mu=self._mu,
                characteristic_length=self._length,
                center_O=self._center_O,
                sigma_position=c.sigma_position,
                sigma_rotation=c.sigma_rotation,
                num_samples=c.robust_samples,
                quantile=c.robust_quantile,
                rng=rng,
                search=self._search,
            )
        )

    def _refine(
        self, X_HO: RigidTransform, q: np.ndarray, fingers: np.ndarray
    ) -> tuple[RigidTransform, np.ndarray] | None:
        """IK: keep touching fingers on the surface, no penetration, coupling; pull the object
        toward the grasp centre (shorter moment arms raise the torque-budget quality)."""
        plant, h = self._plant, self._handles
        self._set(X_HO, q)
        ik = InverseKinematics(plant, self._plant_context, with_joint_limits=True)
        prog = ik.get_mutable_prog()
        q_var = ik.q()
        object_body = plant.get_body(h.object_bodies[0])
        object_geometry = plant.GetCollisionGeometriesForBody(object_body)
        for k, f in enumerate(FINGER_NAMES):
            if fingers[k]:
                distal = plant.GetCollisionGeometriesForBody(
                    plant.GetBodyByName(f"{f}_distal", h.hand)
                )[0]
                for g in object_geometry[:1]:
                    ik.AddDistanceConstraint((distal, g), 0.0, 5e-4)
            middle = plant.GetJointByName(f"{f}_middle", h.hand).position_start()
            distal_q = plant.GetJointByName(f"{f}_distal", h.hand).position_start()
            prog.AddLinearEqualityConstraint(q_var[distal_q] - q_var[middle] == 0)
        ik.AddMinimumDistanceLowerBoundConstraint(0.0, 0.01)
        if self.config.fingertips_only:
            for link in self._non_tip_geometries:
                for g in object_geometry:
                    ik.AddDistanceConstraint((link, g), self.config.fingertip_clearance, np.inf)
        X_WO = self.X_WH @ X_HO
        ik.AddOrientationConstraint(
            plant.world_frame(), X_WO.rotation(), object_body.body_frame(), RotationMatrix(), 0.05
        )
        ik.AddPositionConstraint(
            object_body.body_frame(),
            [0, 0, 0],
            plant.world_frame(),
            X_WO.translation() - 0.006,
            X_WO.translation() + 0.006,
        )
        q0 = plant.GetPositions(self._plant_context)
        p_WC = self.X_WH @ (GRASP_CENTER_H + np.array([0, 0, PALM_TOP_Z_H + 0.04]))
        start = object_body.floating_positions_start()
        prog.AddQuadraticErrorCost(100.0 * np.eye(3), p_WC, q_var[start + 4 : start + 7])
        prog.AddQuadraticErrorCost(0.01 * np.eye(len(q0)), q0, q_var)
        # A few SNOPT iterations suffice: the result is kept only if its quality is higher.
        options = SolverOptions()
        options.SetOption(SnoptSolver.id(), "Major iterations limit", self.config.refine_iterations)
        options.SetOption(SnoptSolver.id(), "Major optimality tolerance", 1e-3)
        result = Solve(prog, q0, options)
        if not result.is_success():
            return None
        plant.SetPositions(self._plant_context, result.GetSolution(q_var))
        X_WO_new = plant.EvalBodyPoseInWorld(self._plant_context, object_body)
        q_full = result.GetSolution(q_var)
        q12 = np.array(
            [q_full[plant.GetJointByName(n, h.hand).position_start()] for n in h.hand_joint_names]
        )
        return self.X_WH.inverse() @ X_WO_new, q12

    def evaluate(
        self, X_HO: RigidTransform, q_open: np.ndarray, q_closed: np.ndarray, rng
    ) -> Grasp | None:
        """Closes, refines and scores one sampled pose; None when rejected."""
        c = self.config
        set_object_pose(
            self._plant, self._plant_context, self._handles.object_bodies[0], self.X_WH @ X_HO
        )
        closure = self._closer.close(self._root, q_open, q_closed)
        fingers = closure.in_contact
        if fingers.sum() < c.min_fingers or not fingers[3]:
            return None
        q = closure.q
        contacts, touching = self._extractor.extract(self._root, threshold=1e-3)
        quality = self.quality(contacts)
        refined = False
        if c.refine:
            result = self._refine(X_HO, q, fingers)
            if result is not None:
                X_HO_r, q_r = result
                self._set(X_HO_r, q_r)
                contacts_r, _ = self._extractor.extract(self._root, threshold=1e-3)
                quality_r = self.quality(contacts_r)
                if quality_r > quality:
                    self.refined_count += 1
                    X_HO, q, contacts, quality, refined = X_HO_r, q_r, contacts_r, quality_r, True
        if quality < c.min_quality or contacts is None:
            return None
        self._set(X_HO, q)
        if c.fingertips_only and not self.only_fingertips_near_object():
            return None
        robust = self._robust(contacts, rng)
        squeeze = np.tile([0.0, c.squeeze, c.squeeze], 4) * fingers.repeat(3)
        return Grasp(
            object_name=self.spec.name,
            X_OH=X_HO.inverse(),
            q=q,
            q_desired=q + squeeze,
            quality=quality,
            robust_quality=robust,
            fingers_in_contact=int(fingers.sum()),
            extras={"refined": refined},
        )

    def plan(
        self,
        num_grasps: int,
        rng: np.random.Generator,
        max_samples: int | None = None,
        progress=None,
    ) -> tuple[list[Grasp], dict]:
        """Samples until `num_grasps` diverse candidates are kept (or `max_samples` tried)."""
        max_samples = max_samples or 20 * num_grasps
        kept: list[Grasp] = []
        stats = {"samples": 0, "closed": 0, "kept": 0, "rejected_similar": 0}
        while len(kept) < num_grasps and stats["samples"] < max_samples:
            stats["samples"] += 1
            X_HO = self.sample_X_HO(rng)
            q_open, q_closed = self._closing_path(rng)
            try:
                grasp = self.evaluate(X_HO, q_open, q_closed, rng)
            except RuntimeError as error:
                # FCL's GJK can fail numerically on nearly touching capsules (a Drake
                # geometry query error); the sample is dropped and counted.
                stats["geometry_errors"] = stats.get("geometry_errors", 0) + 1
                stats["last_geometry_error"] = str(error).splitlines()[0][:200]
                grasp = None
            if grasp is None:
                continue
            stats["closed"] += 1
            if any(_similar(grasp, g, self.config) for g in kept):
                stats["rejected_similar"] += 1
                continue
            kept.append(grasp)
            if progress is not None:
                progress.update(1)
        stats["kept"] = len(kept)
        return kept, stats


def _similar(a: Grasp, b: Grasp, c: GraspPlannerConfig) -> bool:
    """True when two grasps are within all three diversity thresholds."""
    dp = np.linalg.norm(a.X_OH.translation() - b.X_OH.translation())
    dr = (a.X_OH.rotation().inverse() @ b.X_OH.rotation()).ToAngleAxis().angle()
    dq = np.max(np.abs(a.q - b.q))
    return dp < c.diversity_position and dr < c.diversity_rotation and dq < c.diversity_joints
