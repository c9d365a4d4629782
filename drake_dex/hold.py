"""The scripted palm-down hold: close the fingers onto the object, squeeze, and hold.

Used by `drake-dex demo` (with a Meshcat replay and a contact-force plot), by
`drake-dex bench sim`, and by the foundation tests.
"""

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from drake_dex.config_io import load_config
from drake_dex.planning.closing import Q_CLOSED, Q_OPEN, FingerCloser, set_object_pose
from drake_dex.systems.contact_forces import ContactForceLogger, LinkContact
from drake_dex.systems.hand_station import HandStationConfig, MakeHandStation


@dataclass
class HoldScenario:
    """A palm-down hold of the station's first object (load with `load_hold_scenario`)."""

    station: HandStationConfig = field(default_factory=HandStationConfig)
    duration: float = 5.0  # [s] simulated hold
    squeeze: float = 0.1  # [rad] targets beyond contact on the knuckle and middle joints
    contact_log_period: float = 0.01  # [s]; 0 disables contact logging

    def validate(self) -> None:
        self.station.validate()
        if not self.station.objects:
            raise ValueError("a hold scenario needs an object; station.objects is empty")
        if not (np.isfinite(self.duration) and self.duration > 0):
            raise ValueError(f"duration={self.duration} must be positive")
        if not (np.isfinite(self.squeeze) and 0 <= self.squeeze <= 0.5):
            raise ValueError(f"squeeze={self.squeeze} must be within [0, 0.5] rad")


def load_hold_scenario(path: Path | None = None, overrides: str | None = None) -> HoldScenario:
    """Loads a HoldScenario from YAML (file, then overrides); unknown keys are errors."""
    scenario = load_config(HoldScenario, path, overrides, "scenario file")
    scenario.validate()
    return scenario


@dataclass
class HoldResult:
    """What a hold produced."""

    q_contact: np.ndarray  # (12,) joint angles at first contact
    fingers_in_contact: int
    X_WO_initial: RigidTransform
    X_WO_final: RigidTransform
    drift_m: float  # object translation from start to end
    rotation_drift_rad: float
    simulated_s: float
    wall_s: float
    cpu_s: float  # process CPU time of the simulation (robust to other load)
    object_mass: float
    contacts: list[LinkContact]
    net_wrenches: list[tuple[float, np.ndarray]]
    time_step: float
    tau_applied_final: np.ndarray  # (12,) actuation at the end [Nm]

    @property
    def realtime_factor(self) -> float:
        return self.simulated_s / self.wall_s

    def summary(self) -> dict:
        return {
            "drift_m": self.drift_m,
            "rotation_drift_rad": self.rotation_drift_rad,
            "fingers_in_contact": self.fingers_in_contact,
            "simulated_s": self.simulated_s,
            "wall_s": self.wall_s,
            "realtime_factor": self.realtime_factor,
            "cpu_realtime_factor": self.simulated_s / self.cpu_s,
            "time_step": self.time_step,
            "object_mass_kg": self.object_mass,
            "q_contact": self.q_contact.tolist(),
        }


def run_hold(scenario: HoldScenario, meshcat: Meshcat | None = None) -> HoldResult:
    """Simulates the hold; the object starts at `X_HO` and the fingers at first contact."""
    scenario.validate()
    station, h = MakeHandStation(scenario.station, meshcat=meshcat)
    obj = scenario.station.objects[0]
    builder = DiagramBuilder()
    builder.AddNamedSystem("station", station)
    logger = None
    if scenario.contact_log_period > 0:
        logger = builder.AddNamedSystem(
            "contact_logger",
            ContactForceLogger(
                h.plant,
                h.object_bodies[0],
                h.hand_bodies,
                friction=combined_friction(scenario.station.hand_friction, obj.friction),
                period=scenario.contact_log_period,
            ),
        )
        builder.Connect(station.GetOutputPort("contact_results"), logger.contact_results_input)
        builder.Connect(station.GetOutputPort("plant_state"), logger.plant_state_input)
    diagram = builder.Build()
    plant = h.plant
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    station_context = station.GetMyMutableContextFromRoot(root)
    plant_context = plant.GetMyMutableContextFromRoot(root)
    X_WH = plant.EvalBodyPoseInWorld(plant_context, plant.GetBodyByName("hand_base", h.hand))
    X_HO = RigidTransform(RollPitchYaw(obj.X_HO[3:]), obj.X_HO[:3])
    set_object_pose(plant, plant_context, h.object_bodies[0], X_WH @ X_HO)
    closure = FingerCloser(plant, h.scene_graph, h.hand, h.object_bodies).close(
        root, Q_OPEN, Q_CLOSED
    )
    squeeze = np.tile([0.0, scenario.squeeze, scenario.squeeze], 4)
    q_desired = closure.q + squeeze * closure.in_contact.repeat(3)
    station.GetInputPort("hand_q_desired").FixValue(station_context, q_desired)
    h.sensor.initialize(h.sensor.GetMyMutableContextFromRoot(root), closure.q, q_desired)
    X_WO_initial = RigidTransform(station.GetOutputPort("object_pose").Eval(station_context))
    if meshcat is not None:
        meshcat.StartRecording(set_visualizations_while_recording=False)
    simulator.Initialize()
    wall_start, cpu_start = time.perf_counter(), time.process_time()
    simulator.AdvanceTo(scenario.duration)
    wall_s = time.perf_counter() - wall_start
    cpu_s = time.process_time() - cpu_start
    if meshcat is not None:
        meshcat.StopRecording()
        meshcat.PublishRecording()
    X_WO_final = RigidTransform(station.GetOutputPort("object_pose").Eval(station_context))
    R_delta = X_WO_initial.rotation().inverse() @ X_WO_final.rotation()
    return HoldResult(
        q_contact=closure.q,
        fingers_in_contact=int(closure.in_contact.sum()),
        X_WO_initial=X_WO_initial,
        X_WO_final=X_WO_final,
        drift_m=float(np.linalg.norm(X_WO_final.translation() - X_WO_initial.translation())),
        rotation_drift_rad=float(R_delta.ToAngleAxis().angle()),
        simulated_s=root.get_time(),
        wall_s=wall_s,
        cpu_s=cpu_s,
        object_mass=float(plant.get_body(h.object_bodies[0]).get_mass(plant_context)),
        contacts=logger.records if logger else [],
        net_wrenches=logger.net_wrenches if logger else [],
        time_step=scenario.station.time_step,
        tau_applied_final=station.GetOutputPort("hand_tau_applied").Eval(station_context).copy(),
    )


def combined_friction(mu_a: float, mu_b: float) -> float:
    """Drake's combination of two Coulomb coefficients: 2 a b / (a + b)."""
    return 2 * mu_a * mu_b / (mu_a + mu_b)
