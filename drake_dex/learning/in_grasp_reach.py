"""In-grasp reach: whether the hand can turn its object to a goal without letting go, a
kinematic bound on what an in-grasp policy can reach (`drake-dex inhand reach` runs it on
the eval's trials, `drake_dex.learning.reach_evaluation`).

`InGraspReach.reach` walks the geodesic from the grasp's object orientation R_HO toward
the goal R_HG in steps of `ReachConfig.step` and, at each waypoint, solves an inverse
kinematics problem (`pydrake.multibody.inverse_kinematics.InverseKinematics`, SNOPT) for the
hand's joints and the object's pose, from the last waypoint's solution:

- the object's orientation is the waypoint's; its position is free;
- every hand geometry that touches the object at the grasp keeps touching it (a distance
  constraint on the pair: it may roll and slide anywhere on the surface, over edges too;
  with `contacts: fixed` it also stays at the points of both where it touches);
- joints within their limits, each distal joint equal to its middle one (the coupling);
- no pair of geometries penetrates more than `penetration` (the compliant contact's depth;
  the hand's internal pairs are filtered, as in the simulation);
- each joint and the object's position move at most a step from the last waypoint, so the
  waypoints make one continuous motion, not a jump to another solution.

The goal is within reach when the walk gets within the success angle of it. Forces are left
out (whether the contacts carry the weight and the joint torques suffice), as are the
dynamics and the estimate, so the rate bounds from above what a policy that keeps its
contacts can reach on the same trials, up to the local solver missing a feasible waypoint.
"""

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.solvers import Solve
from pydrake.systems.framework import DiagramBuilder
from scipy.spatial.transform import Rotation

from drake_dex.learning.inhand_env import InHandEnvConfig, add_hand_object_copies
from drake_dex.modelgen.hand import FINGER_NAMES
from drake_dex.objects import ObjectSpec
from drake_dex.planning.closing import set_hand_positions
from drake_dex.planning.grasp import Grasp

JOINT_NAMES = ("proximal", "knuckle", "middle", "distal")
REACH_CONTACTS = ("slide", "fixed")  # `ReachConfig.contacts`


@dataclass(frozen=True)
class ReachConfig:
    """How the walk toward a goal is checked."""

    step: float = 0.2  # [rad] between waypoints along the geodesic
    success_angle: float = 0.4  # [rad] the goal counts as reached this near (the env's)
    max_joint_step: float = 0.3  # [rad] a joint's change between waypoints
    max_position_step: float = 0.02  # [m] the object's move between waypoints
    penetration: float = 0.003  # [m] allowed depth of the other geometry
    contact_tolerance: float = 0.001  # [m] hand geometry this near the object touches it
    contacts: str = "slide"
    """"slide": a contact may roll and slide anywhere on the object; "fixed": it stays at
    the points of hand and object where it touches at the grasp (as the scripted rotation
    moves the fingertips)."""

    def __post_init__(self) -> None:
        if self.contacts not in REACH_CONTACTS:
            raise ValueError(f"ReachConfig.contacts={self.contacts!r} must be 'slide' or 'fixed'")
        for name in ("step", "success_angle", "max_joint_step", "max_position_step"):
            if not getattr(self, name) > 0:
                raise ValueError(f"ReachConfig.{name}={getattr(self, name)} must be positive")


DEFAULT_REACH = ReachConfig()


@dataclass(frozen=True)
class Contact:
    """A hand geometry touching the object (at the grasp, or in the plant's current state)."""

    geometries: tuple  # (hand GeometryId, object GeometryId)
    finger_frame: object  # the hand body's frame F
    p_FC: np.ndarray  # the contact point on the hand geometry, in F
    p_OC: np.ndarray  # the contact point on the object, in O


@dataclass(frozen=True)
class Reach:
    """The walk toward one goal."""

    reached: bool  # got within the success angle of the goal
    turned_rad: float  # how far along the geodesic the hand held the object
    needed_rad: float  # how far it had to turn (goal angle less the success angle, >= 0)
    X_HO: np.ndarray  # (4, 4) the object's pose at the last waypoint held


class InGraspReach:
    """The hand and the object, free, in one plant for the reach's inverse kinematics."""

    def __init__(self, spec: ObjectSpec, config: ReachConfig = DEFAULT_REACH):
        self.config = config
        builder = DiagramBuilder()
        plant, _, (hand,), (obj,) = add_hand_object_copies(
            builder, InHandEnvConfig(object=spec.name), [spec]
        )
        self._diagram = builder.Build()
        self._root = self._diagram.CreateDefaultContext()
        self._plant = plant
        self._context = plant.GetMyMutableContextFromRoot(self._root)
        self._hand = hand
        self._body = plant.GetBodyByName("object", obj)
        self._hand_frame = plant.GetFrameByName("hand_base", hand)
        self._object_geometries = set(plant.GetCollisionGeometriesForBody(self._body))
        joints = [
            [plant.GetJointByName(f"{f}_{j}", hand).position_start() for j in JOINT_NAMES]
            for f in FINGER_NAMES
        ]
        self._joint_index = np.array(joints)  # (4 fingers, proximal/knuckle/middle/distal)
        self._hand_q = np.sort(self._joint_index.ravel())
        start = self._body.floating_positions_start()
        self._object_quaternion, self._object_p = start + np.arange(4), start + np.arange(4, 7)

    def _set_grasp(self, grasp: Grasp) -> np.ndarray:
        """The plant at the grasp (the hand's joints, the object at X_HO); its positions."""
        set_hand_positions(self._plant, self._context, self._hand, grasp.q)
        return self._place_object(grasp.X_HO)

    def set_state(self, hand_q: np.ndarray, X_HO: np.ndarray) -> np.ndarray:
        """The plant with the hand's joints at `hand_q` (16: proximal, knuckle, middle,
        distal of each finger, the hand instance's order) and the object at X_HO (4, 4);
        its positions."""
        self._plant.SetPositions(self._context, self._hand, hand_q)
        return self._place_object(RigidTransform(X_HO))

    def _place_object(self, X_HO: RigidTransform) -> np.ndarray:
        """The object at X_HO in the plant; the plant's positions."""
        X_WH = self._hand_frame.CalcPoseInWorld(self._context)
        self._plant.SetFreeBodyPose(self._context, self._body, X_WH @ X_HO)
        return self._plant.GetPositions(self._context).copy()

    def _query(self):
        return self._plant.get_geometry_query_input_port().Eval(self._context)

    def contacts(self, grasp: Grasp) -> list[Contact]:
        """The hand geometries within `contact_tolerance` of the object at the grasp."""
        self._set_grasp(grasp)
        return self.current_contacts()

    def current_contacts(self) -> list[Contact]:
        """The hand geometries within `contact_tolerance` of the object in the plant's
        current state (penetrating ones included)."""
        query = self._query()
        inspector = query.inspector()
        contacts = []
        for pair in query.ComputeSignedDistancePairwiseClosestPoints(self.config.contact_tolerance):
            if pair.id_B in self._object_geometries:
                hand, obj, p_HandC, p_ObjC = pair.id_A, pair.id_B, pair.p_ACa, pair.p_BCb
            elif pair.id_A in self._object_geometries:
                hand, obj, p_HandC, p_ObjC = pair.id_B, pair.id_A, pair.p_BCb, pair.p_ACa
            else:
                continue
            body = self._plant.GetBodyFromFrameId(inspector.GetFrameId(hand))
            contacts.append(
                Contact(
                    geometries=(hand, obj),
                    finger_frame=body.body_frame(),
                    p_FC=inspector.GetPoseInFrame(hand) @ p_HandC,
                    p_OC=inspector.GetPoseInFrame(obj) @ p_ObjC,
                )
            )
        return sorted(contacts, key=lambda c: [g.get_value() for g in c.geometries])

    def _waypoint(
        self,
        contacts: list[Contact],
        R_HO: RotationMatrix,
        q_previous: np.ndarray,
        contact_slide_cost: float = 0.0,
    ) -> np.ndarray | None:
        """Positions near `q_previous` that hold the object at orientation R_HO, or None;
        `contact_slide_cost` [1/m^2]: on each contact point's move over the object."""
        c, plant = self.config, self._plant
        ik = InverseKinematics(plant, self._context, with_joint_limits=True)
        q = ik.q()
        ik.AddOrientationConstraint(
            self._hand_frame, R_HO, self._body.body_frame(), RotationMatrix(), 1e-3
        )
        if contact_slide_cost > 0:
            for contact in contacts:
                ik.AddPositionCost(
                    self._body.body_frame(),
                    contact.p_OC,
                    contact.finger_frame,
                    contact.p_FC,
                    contact_slide_cost * np.eye(3),
                )
        for contact in contacts:
            ik.AddDistanceConstraint(contact.geometries, -c.penetration, c.contact_tolerance)
            if c.contacts == "fixed":
                tolerance = np.full(3, c.contact_tolerance)
                ik.AddPositionConstraint(
                    contact.finger_frame,
                    contact.p_FC,
                    self._body.body_frame(),
                    contact.p_OC - tolerance,
                    contact.p_OC + tolerance,
                )
        prog = ik.prog()
        for middle, distal in self._joint_index[:, 2:]:
            prog.AddLinearEqualityConstraint(q[middle] - q[distal] == 0)
        for index, step in (
            (self._hand_q, c.max_joint_step),
            (self._object_p, c.max_position_step),
        ):
            prog.AddBoundingBoxConstraint(
                q_previous[index] - step, q_previous[index] + step, q[index]
            )
        ik.AddMinimumDistanceLowerBoundConstraint(-c.penetration, 0.01)
        guess = q_previous.copy()  # the object turned in place to the waypoint
        R_WH = self._hand_frame.CalcPoseInWorld(self._context).rotation()
        guess[self._object_quaternion] = (R_WH @ R_HO).ToQuaternion().wxyz()
        result = Solve(prog, guess)
        return result.GetSolution(q) if result.is_success() else None

    def turn(
        self,
        hand_q: np.ndarray,
        X_HO: np.ndarray,
        R_HO_next: np.ndarray,
        contact_slide_cost: float = 0.0,
    ) -> np.ndarray | None:
        """One waypoint from the state (`hand_q`, X_HO) of `set_state`: the hand's joints (16)
        that hold the object at orientation R_HO_next with the contacts it has now, or None
        when it has none or the solver finds no such joints. With `contact_slide_cost`
        [1/m^2], the joints of least slide of the contact points over the object; without,
        the feasible joints the solver finds from the current ones."""
        q = self.set_state(hand_q, X_HO)
        contacts = self.current_contacts()
        if not contacts:
            return None
        q_next = self._waypoint(contacts, RotationMatrix(R_HO_next), q, contact_slide_cost)
        if q_next is None:
            return None
        self._plant.SetPositions(self._context, q_next)
        return self._plant.GetPositionsFromArray(self._hand, q_next)

    def reach(self, grasp: Grasp, R_HG: np.ndarray) -> Reach:
        """Walks from the grasp toward the goal R_HG (see the module docstring)."""
        contacts = self.contacts(grasp)  # (this sets the plant to the grasp)
        q = self._plant.GetPositions(self._context).copy()
        R_HO = grasp.X_HO.rotation().matrix()
        rotvec = Rotation.from_matrix(R_HO.T @ np.asarray(R_HG)).as_rotvec()
        angle = float(np.linalg.norm(rotvec))
        needed = max(0.0, angle - self.config.success_angle)
        if needed == 0.0:
            return Reach(True, 0.0, 0.0, grasp.X_HO.GetAsMatrix4())
        if not contacts:
            return Reach(False, 0.0, needed, grasp.X_HO.GetAsMatrix4())
        num_steps = int(np.ceil(needed / self.config.step))
        turned = 0.0
        for t in np.linspace(needed / num_steps, needed, num_steps):
            turn = Rotation.from_rotvec(rotvec * t / angle).as_matrix()
            q_next = self._waypoint(contacts, RotationMatrix(R_HO @ turn), q)
            if q_next is None:
                return Reach(False, turned, needed, self._X_HO(q))
            q, turned = q_next, float(t)
        return Reach(True, turned, needed, self._X_HO(q))

    def object_pose(self) -> np.ndarray:
        """X_HO (4, 4) of the last `turn`'s solution (or of the plant's state)."""
        return self._X_HO(self._plant.GetPositions(self._context))

    def _X_HO(self, q: np.ndarray) -> np.ndarray:
        self._plant.SetPositions(self._context, q)
        return self._plant.CalcRelativeTransform(
            self._context, self._hand_frame, self._body.body_frame()
        ).GetAsMatrix4()
