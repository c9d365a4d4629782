"""Hand-object contacts of a configuration as `GraspContacts` for the quality metrics.

Contacts are the closest points between each finger link and the object closer than a
threshold (SceneGraph signed distances); each comes with the translational Jacobian of
the finger point with respect to that finger's three actuated joints, expressed in the
object frame. The distal joint follows the middle joint (coupler), so its column is added
to the middle joint's.
"""

import numpy as np
from pydrake.geometry import SceneGraph
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex, JacobianWrtVariable, ModelInstanceIndex
from pydrake.systems.framework import Context

from drake_dex.modelgen.hand import FINGER_NAMES
from drake_dex.planning.grasp_quality import GraspContacts

FINGER_LINKS = ("knuckle", "middle", "distal")


class GraspContactExtractor:
    """Builds `GraspContacts` from a plant configuration."""

    def __init__(
        self,
        plant: MultibodyPlant,
        scene_graph: SceneGraph,
        hand: ModelInstanceIndex,
        object_body: BodyIndex,
        torque_limit: float,
    ):
        self._plant = plant
        self._scene_graph = scene_graph
        self._object_body = plant.get_body(object_body)
        self._object_geometries = set(plant.GetCollisionGeometriesForBody(self._object_body))
        self._geometry_to_link = {}
        for k, f in enumerate(FINGER_NAMES):
            for link in FINGER_LINKS:
                body = plant.GetBodyByName(f"{f}_{link}", hand)
                for g in plant.GetCollisionGeometriesForBody(body):
                    self._geometry_to_link[g] = (k, body)
        # Velocity indices of each finger's (proximal, knuckle, middle + distal).
        self._finger_dofs = []
        for f in FINGER_NAMES:
            v = {
                s: plant.GetJointByName(f"{f}_{s}", hand).velocity_start()
                for s in ("proximal", "knuckle", "middle", "distal")
            }
            self._finger_dofs.append(v)
        self._tau_max = tuple(np.full(3, torque_limit) for _ in FINGER_NAMES)

    def extract(
        self, root_context: Context, threshold: float = 1e-3
    ) -> tuple[GraspContacts | None, np.ndarray]:
        """Contacts closer than `threshold` [m] (at most two per finger); None when none.

        Returns:
            (contacts, fingers): contacts in the object frame, and a (4,) bool array of the
            fingers that touch.
        """
        plant = self._plant
        plant_context = plant.GetMyContextFromRoot(root_context)
        query = self._scene_graph.get_query_output_port().Eval(
            self._scene_graph.GetMyContextFromRoot(root_context)
        )
        inspector = query.inspector()
        X_WO = plant.EvalBodyPoseInWorld(plant_context, self._object_body)
        X_OW = X_WO.inverse()
        p_O, n_O, finger_index, jacobians = [], [], [], []
        best: dict[tuple[int, str], tuple[float, object]] = {}
        for pair in query.ComputeSignedDistancePairwiseClosestPoints(threshold):
            if pair.id_A in self._object_geometries and pair.id_B in self._geometry_to_link:
                finger_id, object_id, p_FC, p_OgC, sign = (
                    pair.id_B,
                    pair.id_A,
                    pair.p_BCb,
                    pair.p_ACa,
                    1.0,
                )
            elif pair.id_B in self._object_geometries and pair.id_A in self._geometry_to_link:
                finger_id, object_id, p_FC, p_OgC, sign = (
                    pair.id_A,
                    pair.id_B,
                    pair.p_ACa,
                    pair.p_BCb,
                    -1.0,
                )
            else:
                continue
            k, body = self._geometry_to_link[finger_id]
            key = (k, body.name())
            if key not in best or pair.distance < best[key][0]:
                # nhat_BA_W points from B into A; `sign` turns it into "into the object".
                n_W = sign * np.asarray(pair.nhat_BA_W)
                n_W = n_W / np.linalg.norm(n_W)  # unit to machine precision for the metrics
                p_WC_object = query.GetPoseInWorld(object_id) @ p_OgC
                p_BC = inspector.GetPoseInFrame(finger_id) @ p_FC
                best[key] = (pair.distance, (k, body, p_BC, p_WC_object, n_W))
        fingers = np.zeros(len(FINGER_NAMES), bool)
        # At most the two closest links per finger: their force polytopes have closed-form
        # vertices (three contacts on one finger would need an LP per direction).
        per_finger: dict[int, int] = {}
        kept = []
        for distance, item in sorted(best.values(), key=lambda entry: entry[0]):
            if per_finger.get(item[0], 0) < 2:
                per_finger[item[0]] = per_finger.get(item[0], 0) + 1
                kept.append((distance, item))
        for _, (k, body, p_BC, p_WC, n_W) in sorted(kept, key=lambda item: item[1][0]):
            J_W = plant.CalcJacobianTranslationalVelocity(
                plant_context,
                JacobianWrtVariable.kV,
                body.body_frame(),
                p_BC,
                plant.world_frame(),
                plant.world_frame(),
            )
            dofs = self._finger_dofs[k]
            J_finger_W = np.stack(
                [
                    J_W[:, dofs["proximal"]],
                    J_W[:, dofs["knuckle"]],
                    J_W[:, dofs["middle"]] + J_W[:, dofs["distal"]],
                ],
                axis=1,
            )
            R_OW = X_OW.rotation().matrix()
            p_O.append(X_OW @ p_WC)
            n_O.append(R_OW @ n_W)
            jacobians.append(R_OW @ J_finger_W)
            finger_index.append(k)
            fingers[k] = True
        if not p_O:
            return None, fingers
        contacts = GraspContacts(
            p_O=np.array(p_O),
            n_O=np.array(n_O),
            finger_index=np.array(finger_index, dtype=int),
            J=tuple(jacobians),
            tau_max=self._tau_max,
        )
        return contacts, fingers
