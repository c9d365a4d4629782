"""Closing the fingers onto an object kinematically: each finger moves along a straight
joint-space path from an open to a closed configuration and stops at first contact.

Distances come from SceneGraph's signed-distance queries on the collision primitives, so
the result is exactly what the simulator will see at t = 0.
"""

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import GeometryId, SceneGraph
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex, ModelInstanceIndex
from pydrake.systems.framework import Context

from drake_dex.modelgen.hand import FINGER_NAMES

# Hand open: fingers straight, slightly flexed, no abduction. Closed: fully curled.
Q_OPEN = np.tile([0.0, -0.34, -0.1], 4)
Q_CLOSED = np.tile([0.0, 1.4, 1.2], 4)


def set_hand_positions(
    plant: MultibodyPlant, plant_context: Context, hand: ModelInstanceIndex, q: np.ndarray
) -> None:
    """Sets the 12 actuated joints and the coupled distal joints (distal = middle)."""
    q = np.asarray(q, float)
    if q.shape != (12,) or not np.all(np.isfinite(q)):
        raise ValueError(f"hand q must be 12 finite values, got {q}")
    for k, f in enumerate(FINGER_NAMES):
        for j, suffix in enumerate(("proximal", "knuckle", "middle")):
            plant.GetJointByName(f"{f}_{suffix}", hand).set_angle(plant_context, q[3 * k + j])
        plant.GetJointByName(f"{f}_distal", hand).set_angle(plant_context, q[3 * k + 2])


@dataclass
class ContactClosure:
    """The result of closing the fingers: the contact configuration and per-finger distances."""

    q: np.ndarray  # (12,) joint angles at first contact (or fully closed if no contact)
    in_contact: np.ndarray  # (4,) bool per finger
    distance: np.ndarray  # (4,) closest finger-object signed distance at q [m]


class FingerCloser:
    """Closes fingers onto the object bodies of a plant at a given object pose."""

    def __init__(
        self,
        plant: MultibodyPlant,
        scene_graph: SceneGraph,
        hand: ModelInstanceIndex,
        object_bodies: list[BodyIndex],
        extra_bodies: list[BodyIndex] | None = None,
    ):
        self._plant = plant
        self._scene_graph = scene_graph
        self._hand = hand

        def geometries(body_names: list[str]) -> set[GeometryId]:
            ids: set[GeometryId] = set()
            for name in body_names:
                ids.update(plant.GetCollisionGeometriesForBody(plant.GetBodyByName(name, hand)))
            return ids

        self._finger_geometries = [
            geometries([f"{f}_knuckle", f"{f}_middle", f"{f}_distal"]) for f in FINGER_NAMES
        ]
        self._obstacle_geometries: set[GeometryId] = set()
        for b in list(object_bodies) + list(extra_bodies or []):
            self._obstacle_geometries.update(plant.GetCollisionGeometriesForBody(plant.get_body(b)))

    def finger_distances(self, root_context: Context, plant_context: Context) -> np.ndarray:
        """Smallest signed distance of each finger to the obstacles (clipped at 0.1 m)."""
        sg_context = self._scene_graph.GetMyContextFromRoot(root_context)
        query = self._scene_graph.get_query_output_port().Eval(sg_context)
        distances = np.full(4, 0.1)
        for pair in query.ComputeSignedDistancePairwiseClosestPoints(0.1):
            ids = {pair.id_A, pair.id_B}
            if not ids & self._obstacle_geometries:
                continue
            for k, finger in enumerate(self._finger_geometries):
                if ids & finger:
                    distances[k] = min(distances[k], pair.distance)
        return distances

    def close(
        self,
        root_context: Context,
        q_open: np.ndarray = Q_OPEN,
        q_closed: np.ndarray = Q_CLOSED,
        tolerance: float = 1e-4,
        iterations: int = 14,
    ) -> ContactClosure:
        """Bisects, per finger, the first point on the path q_open -> q_closed within
        `tolerance` of touching; object poses must already be set in `root_context`."""
        plant_context = self._plant.GetMyMutableContextFromRoot(root_context)
        q_open, q_closed = np.asarray(q_open, float), np.asarray(q_closed, float)
        set_hand_positions(self._plant, plant_context, self._hand, q_open)
        d_open = self.finger_distances(root_context, plant_context)
        if np.any(d_open < 0):
            # An open finger already penetrating: the pose is infeasible for this hand.
            return ContactClosure(q_open.copy(), np.zeros(4, bool), d_open)
        lo, hi = np.zeros(4), np.ones(4)
        set_hand_positions(self._plant, plant_context, self._hand, q_closed)
        touches = self.finger_distances(root_context, plant_context) < tolerance
        for _ in range(iterations):
            s = np.where(touches, 0.5 * (lo + hi), 1.0)
            q = q_open + np.repeat(s, 3) * (q_closed - q_open)
            set_hand_positions(self._plant, plant_context, self._hand, q)
            d = self.finger_distances(root_context, plant_context)
            inside = d < tolerance
            hi = np.where(touches & inside, s, hi)
            lo = np.where(touches & ~inside, s, lo)
        s = np.where(touches, lo, 1.0)
        q = q_open + np.repeat(s, 3) * (q_closed - q_open)
        set_hand_positions(self._plant, plant_context, self._hand, q)
        d = self.finger_distances(root_context, plant_context)
        return ContactClosure(q, touches, d)


def set_object_pose(
    plant: MultibodyPlant, plant_context: Context, body: BodyIndex, X_WO: RigidTransform
) -> None:
    plant.SetFreeBodyPose(plant_context, plant.get_body(body), X_WO)
