"""Grasp stability in simulation: hand pointing down, the impedance controller squeezing
slightly inside contact, the object must stay within 1 cm and 0.1 rad of its start for
the hold, and also while test disturbance forces push it along +-x, +-y, +-z.

One station is built per tester and reused: each trial only resets the context.
"""

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.analysis import Simulator

from drake_dex.objects import ObjectSpec
from drake_dex.planning.closing import set_hand_positions, set_object_pose
from drake_dex.planning.grasp import Grasp
from drake_dex.systems.hand_station import HandStationConfig, MakeHandStation, ObjectConfig

DISTURBANCE_DIRECTIONS = np.array(
    [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=float
)


@dataclass
class StabilityConfig:
    """The stability test (issue: 1 cm and 0.1 rad over a 2 s hold, plus disturbances)."""

    settle_s: float = 0.5  # [s] the load transfers into the compliant fingers first; the
    # reference pose is the one after settling
    max_settle_translation: float = 0.02  # [m] allowed while settling
    max_settle_rotation: float = 0.3  # [rad]
    hold_s: float = 2.0  # [s] undisturbed hold
    disturbance_s: float = 0.3  # [s] each disturbance push, one after the other
    disturbance_force: float = 1.0  # [N] magnitude, about a third of the cuboid's weight
    max_translation: float = 0.01  # [m]
    max_rotation: float = 0.1  # [rad]
    friction: float = 0.9
    time_step: float = 0.01


@dataclass
class StabilityResult:
    stable: bool
    max_translation: float  # [m] largest object displacement from its start
    max_rotation: float  # [rad]
    failed_phase: str  # "" when stable, else "hold" or the disturbance direction


class StabilityTester:
    """Simulates grasps of one object and reports whether they hold."""

    def __init__(self, spec: ObjectSpec, config: StabilityConfig | None = None):
        config = config or StabilityConfig()
        self.config = config
        station_config = HandStationConfig(
            time_step=config.time_step,
            objects=[ObjectConfig.for_spec(spec, config.friction)],
            hand_friction=config.friction,
        )
        self._station, self._h = MakeHandStation(station_config)
        self._simulator = Simulator(self._station)
        self._root = self._simulator.get_mutable_context()
        self._plant_context = self._h.plant.GetMyMutableContextFromRoot(self._root)
        self._default_state = self._root.Clone()
        plant = self._h.plant
        self._object_body = plant.get_body(self._h.object_bodies[0])
        self.X_WH = plant.EvalBodyPoseInWorld(
            self._plant_context, plant.GetBodyByName("hand_base", self._h.hand)
        )
        self._weight = self._object_body.default_mass() * 9.81

    def _disturbance(self, direction: np.ndarray | None) -> AbstractValue:
        forces = []
        if direction is not None:
            force = ExternallyAppliedSpatialForce()
            force.body_index = self._object_body.index()
            force.p_BoBq_B = self._object_body.default_com()
            force.F_Bq_W = SpatialForce(np.zeros(3), self.config.disturbance_force * direction)
            forces.append(force)
        return forces

    def test(self, grasp: Grasp) -> StabilityResult:
        c = self.config
        self._root.SetTimeStateAndParametersFrom(self._default_state)
        plant = self._h.plant
        X_WO0 = self.X_WH @ grasp.X_HO
        set_object_pose(plant, self._plant_context, self._h.object_bodies[0], X_WO0)
        set_hand_positions(plant, self._plant_context, self._h.hand, grasp.q)
        self._station.GetInputPort("hand_q_desired").FixValue(self._root, grasp.q_desired)
        force_port = self._station.GetInputPort("applied_spatial_force")
        force_port.FixValue(self._root, self._disturbance(None))
        self._simulator.Initialize()
        phases = [("hold", None, c.hold_s)] + [
            (f"push {d.astype(int).tolist()}", d, c.disturbance_s) for d in DISTURBANCE_DIRECTIONS
        ]
        step = 0.1
        self._simulator.AdvanceTo(c.settle_s)
        X_WO_settled = plant.EvalBodyPoseInWorld(self._plant_context, self._object_body)
        settle_p = float(np.linalg.norm(X_WO_settled.translation() - X_WO0.translation()))
        settle_r = float(
            (X_WO0.rotation().inverse() @ X_WO_settled.rotation()).ToAngleAxis().angle()
        )
        if settle_p > c.max_settle_translation or settle_r > c.max_settle_rotation:
            return StabilityResult(False, settle_p, settle_r, "settle")
        X_WO0 = RigidTransform(X_WO_settled)
        worst_p, worst_r, t = 0.0, 0.0, c.settle_s
        for name, direction, duration in phases:
            force_port.FixValue(self._root, self._disturbance(direction))
            for _ in range(int(round(duration / step))):
                t += step
                self._simulator.AdvanceTo(t)
                X_WO = plant.EvalBodyPoseInWorld(self._plant_context, self._object_body)
                dp = float(np.linalg.norm(X_WO.translation() - X_WO0.translation()))
                dr = float((X_WO0.rotation().inverse() @ X_WO.rotation()).ToAngleAxis().angle())
                worst_p, worst_r = max(worst_p, dp), max(worst_r, dr)
                if dp > c.max_translation or dr > c.max_rotation:
                    return StabilityResult(False, worst_p, worst_r, name)
        return StabilityResult(True, worst_p, worst_r, "")
