"""Grasp filters of the full pipeline, for an object resting on the table at `X_WO`:

- `TableCollisionFilter`: no hand-table contact at the grasp, and none with the table or the
  object while the open hand descends onto the grasp pose from above.
- `ReachabilityFilter`: the arm's inverse kinematics reaches the grasp's hand pose.
"""

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.solvers import Solve
from pydrake.systems.framework import DiagramBuilder

from drake_dex.assets import ARM_URL, HAND_URL, TABLE_URL, ConfigureParser, add_object
from drake_dex.modelgen.arm import arm_joint_names
from drake_dex.objects import ObjectSpec
from drake_dex.planning.closing import Q_OPEN, set_hand_positions
from drake_dex.planning.grasp import Grasp


@dataclass
class FilterResult:
    kept: list[Grasp]
    rejected: dict[int, str]  # index of the input grasp -> reason


class TableCollisionFilter:
    """Rejects grasps whose hand touches the table, or hits the object on the way in."""

    def __init__(
        self,
        spec: ObjectSpec,
        approach_height: float = 0.1,
        margin: float = 0.0,
        approach_steps: int = 6,
    ):
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
        parser = Parser(plant)
        ConfigureParser(parser)
        (self._hand,) = parser.AddModels(url=HAND_URL)
        (table,) = parser.AddModels(url=TABLE_URL)
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("table_top", table))
        self._object = add_object(parser, spec, "object")
        plant.Finalize()
        self._diagram = builder.Build()
        self._plant, self._scene_graph = plant, scene_graph
        self._context = self._diagram.CreateDefaultContext()
        self._plant_context = plant.GetMyMutableContextFromRoot(self._context)
        self._hand_base = plant.GetBodyByName("hand_base", self._hand)
        self._object_body = plant.GetBodyByName("object", self._object)
        hand_geometries = set()
        for b in plant.GetBodyIndices(self._hand):
            hand_geometries.update(plant.GetCollisionGeometriesForBody(plant.get_body(b)))
        self._hand_geometries = hand_geometries
        self._table_geometries = set(
            plant.GetCollisionGeometriesForBody(plant.GetBodyByName("table_top", table))
        )
        self._object_geometries = set(plant.GetCollisionGeometriesForBody(self._object_body))
        self._approach_height = approach_height
        self._margin = margin
        self._approach_steps = approach_steps

    def _min_distance(self, obstacles: set) -> float:
        query = self._scene_graph.get_query_output_port().Eval(
            self._scene_graph.GetMyContextFromRoot(self._context)
        )
        d = np.inf
        for pair in query.ComputeSignedDistancePairwiseClosestPoints(0.05):
            ids = {pair.id_A, pair.id_B}
            if ids & self._hand_geometries and ids & obstacles:
                d = min(d, pair.distance)
        return d

    def check(self, grasp: Grasp, X_WO: RigidTransform) -> str:
        """'' when the grasp passes, else the reason."""
        plant, ctx = self._plant, self._plant_context
        plant.SetFreeBodyPose(ctx, self._object_body, X_WO)
        X_WH = X_WO @ grasp.X_OH
        plant.SetFreeBodyPose(ctx, self._hand_base, X_WH)
        set_hand_positions(plant, ctx, self._hand, grasp.q)
        d = self._min_distance(self._table_geometries)
        if d < self._margin:
            return f"hand touches the table at the grasp (distance {d:.4f} m)"
        q_open = Q_OPEN.copy()
        q_open[0::3] = grasp.q[0::3]
        for s in np.linspace(1.0, 0.0, self._approach_steps)[:-1]:
            X = RigidTransform(
                X_WH.rotation(), X_WH.translation() + [0, 0, s * self._approach_height]
            )
            plant.SetFreeBodyPose(ctx, self._hand_base, X)
            set_hand_positions(plant, ctx, self._hand, q_open)
            d = self._min_distance(self._table_geometries | self._object_geometries)
            if d < self._margin:
                return (
                    "open hand collides on the approach at "
                    f"{s * self._approach_height:.3f} m above the grasp"
                )
        return ""

    def __call__(self, grasps: list[Grasp], X_WO: RigidTransform) -> FilterResult:
        kept, rejected = [], {}
        for i, g in enumerate(grasps):
            reason = self.check(g, X_WO)
            if reason:
                rejected[i] = reason
            else:
                kept.append(g)
        return FilterResult(kept, rejected)


class ReachabilityFilter:
    """Rejects grasps whose hand pose the arm (base at `X_WArm`) cannot reach."""

    def __init__(
        self,
        X_WArm: RigidTransform | None = None,
        position_tolerance: float = 1e-3,
        angle_tolerance: float = 0.01,
    ):
        X_WArm = X_WArm if X_WArm is not None else RigidTransform([-0.55, 0.0, 0.0])
        builder = DiagramBuilder()
        plant, _ = AddMultibodyPlantSceneGraph(builder, 0.0)
        parser = Parser(plant)
        ConfigureParser(parser)
        (arm,) = parser.AddModels(url=ARM_URL)
        (hand,) = parser.AddModels(url=HAND_URL)
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("iiwa_link_0", arm), X_WArm)
        plant.WeldFrames(
            plant.GetFrameByName("iiwa_flange", arm), plant.GetFrameByName("hand_base", hand)
        )
        plant.Finalize()
        self._diagram = builder.Build()
        self._plant = plant
        self._arm = arm
        self._hand_frame = plant.GetFrameByName("hand_base", hand)
        self._context = self._diagram.CreateDefaultContext()
        self._q_nominal = np.zeros(plant.num_positions())
        q_nominal = [0.0, 0.6, 0.0, -1.4, 0.0, -0.4, 0.0]
        for name, value in zip(arm_joint_names(), q_nominal, strict=True):
            self._q_nominal[plant.GetJointByName(name, arm).position_start()] = value
        self._position_tolerance = position_tolerance
        self._angle_tolerance = angle_tolerance

    def solve(self, X_WH: RigidTransform) -> np.ndarray | None:
        """Arm joint angles that put the hand base at `X_WH`, or None when unreachable."""
        plant_context = self._plant.GetMyMutableContextFromRoot(self._context)
        ik = InverseKinematics(self._plant, plant_context, with_joint_limits=True)
        tol = self._position_tolerance
        ik.AddPositionConstraint(
            self._hand_frame,
            [0, 0, 0],
            self._plant.world_frame(),
            X_WH.translation() - tol,
            X_WH.translation() + tol,
        )
        ik.AddOrientationConstraint(
            self._plant.world_frame(),
            X_WH.rotation(),
            self._hand_frame,
            RigidTransform().rotation(),
            self._angle_tolerance,
        )
        prog = ik.get_mutable_prog()
        prog.AddQuadraticErrorCost(np.eye(len(self._q_nominal)), self._q_nominal, ik.q())
        result = Solve(prog, self._q_nominal)
        return result.GetSolution(ik.q()) if result.is_success() else None

    def __call__(self, grasps: list[Grasp], X_WO: RigidTransform) -> FilterResult:
        kept, rejected = [], {}
        for i, g in enumerate(grasps):
            if self.solve(X_WO @ g.X_OH) is None:
                rejected[i] = "arm cannot reach the hand pose"
            else:
                kept.append(g)
        return FilterResult(kept, rejected)
