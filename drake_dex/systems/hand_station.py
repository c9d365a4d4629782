"""The HandStation: plant + scene graph + DLR Hand II (optionally on the arm) + objects +
impedance control + joint sensing, built from a YAML-loadable config.

Exported ports (names a user can guess):
    inputs:  hand_q_desired (12); applied_spatial_force (optional external wrenches, e.g.
             test disturbances); arm_q_desired (7, with the arm)
    outputs: hand_q_measured, hand_q_desired_measured, hand_tau_measured (12, sampled
             at the sensor rate with noise), hand_history (z(t), 6 x 24), hand_state
             (true q, v of the 12 actuated joints), hand_tau_applied (true actuation),
             object_pose (RigidTransform X_WO of the first object), plant_state,
             contact_results, body_poses, query_object; arm_q_measured (7, with the arm).
"""

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.common.schema import Transform
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    Meshcat,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    ProximityProperties,
    Role,
    RoleAssign,
    SceneGraph,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CoulombFriction,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import BodyIndex, ModelInstanceIndex
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, LeafSystem, OutputPort
from pydrake.systems.primitives import MatrixGain, PassThrough

from drake_dex.assets import ARM_URL, HAND_URL, TABLE_URL, ConfigureParser, add_object
from drake_dex.config_io import load_config
from drake_dex.modelgen.arm import arm_joint_names
from drake_dex.modelgen.hand import FINGER_NAMES, actuated_joint_names
from drake_dex.objects import WOOD_DENSITY, ObjectSpec, Primitive, get_object, is_registered
from drake_dex.systems.impedance import (
    ImpedanceConfig,
    ImpedanceController,
    actuator_joint_names,
    add_gravity_compensation,
    configure_pd_actuators,
    connect_impedance,
)
from drake_dex.systems.sensing import JointSensor, SensorConfig

NUM_HAND_JOINTS = 12
HAND_MODEL_NAME = "dlr_hand_ii"
ARM_MODEL_NAME = "iiwa14"
# Hand pointing downwards: H's z axis (the direction the fingers extend) along -z of W.
R_WH_PALM_DOWN_RPY_DEG = (180.0, 0.0, 0.0)


def palm_down_X_WH(height: float = 0.5, yaw: float = 0.0) -> RigidTransform:
    """Hand base pose with the fingers pointing down, rotated by `yaw` about world z."""
    R_WH = RotationMatrix.MakeZRotation(yaw) @ RotationMatrix.MakeXRotation(np.pi)
    return RigidTransform(R_WH, [0.0, 0.0, height])


def _palm_down_transform() -> Transform:
    return Transform(palm_down_X_WH())


@dataclass
class ObjectConfig:
    """An object in the station."""

    name: str = "cuboid"  # a registered object (see drake_dex.objects.OBJECTS), or the
    # name of the object that `primitives` defines
    primitives: list[Primitive] = field(default_factory=list)
    """An object of one's own (primitives or meshes); empty = the registered `name`."""
    density: float = WOOD_DENSITY  # [kg/m^3] of an object given by `primitives`
    mass: float | None = None  # [kg] overrides the density-derived mass when given
    friction: float = 0.9  # Coulomb coefficient of the object surface
    X_HO: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.215, 0.0, 0.0, 0.0])
    """Initial pose in the hand frame, xyz [m] then rpy [rad]."""

    @classmethod
    def for_spec(cls, spec: ObjectSpec, friction: float = 0.9) -> "ObjectConfig":
        """The config of any object: by name if registered and unmodified, else inline."""
        registered = is_registered(spec)
        return cls(
            name=spec.name,
            primitives=[] if registered else list(spec.primitives),
            density=spec.density,
            mass=None if registered else spec.mass,
            friction=friction,
        )

    def spec(self) -> ObjectSpec:
        if self.primitives:
            spec = ObjectSpec(self.name, list(self.primitives), self.density, self.mass)
        else:
            spec = get_object(self.name)
        if self.mass is not None:
            if not (np.isfinite(self.mass) and self.mass > 0):
                raise ValueError(f"object {self.name!r} mass={self.mass} must be positive")
            spec = ObjectSpec(spec.name, spec.primitives, spec.density, self.mass, spec.color)
        if not (np.isfinite(self.friction) and self.friction > 0):
            raise ValueError(f"object {self.name!r} friction={self.friction} must be positive")
        if len(self.X_HO) != 6 or not np.all(np.isfinite(self.X_HO)):
            raise ValueError(f"object {self.name!r} X_HO={self.X_HO} must be 6 finite values")
        return spec


@dataclass
class HandStationConfig:
    """Everything that defines a HandStation; load with `load_station_config`."""

    time_step: float = 0.01  # [s] discrete plant step
    contact_model: str = "point"  # point | hydroelastic_with_fallback
    discrete_contact_approximation: str = "sap"  # sap | lagged | similar (all implicit)
    base: str = "welded"  # welded | floating | arm
    X_WH: Transform = field(default_factory=_palm_down_transform)
    """Hand base pose (welded base) or initial pose (floating base)."""
    X_WArm: Transform = field(default_factory=Transform)
    """Arm base pose (base = arm)."""
    arm_q0: list[float] = field(default_factory=lambda: [0.0, 0.6, 0.0, -1.4, 0.0, -0.4, 0.0])
    hand_friction: float = 0.9  # Coulomb coefficient of the hand links
    # SAP near-rigid threshold; the default 1.0 softens contacts of the 25 g distal links
    # to ~400 N/m.
    sap_near_rigid_threshold: float = 0.01
    point_contact_stiffness: float = 1e5  # [N/m] of hand and object geometries (combined in series)
    table: bool = False  # add the table, top surface at z = 0
    gravity: bool = True
    objects: list[ObjectConfig] = field(default_factory=lambda: [ObjectConfig()])
    impedance: ImpedanceConfig = field(default_factory=ImpedanceConfig)
    arm_impedance: ImpedanceConfig = field(
        default_factory=lambda: ImpedanceConfig(kp=800.0, kd=80.0, torque_limit=320.0)
    )
    sensors: SensorConfig = field(default_factory=SensorConfig)

    def validate(self) -> None:
        if not (np.isfinite(self.time_step) and self.time_step > 0):
            raise ValueError(f"time_step={self.time_step} must be positive")
        if self.contact_model not in ("point", "hydroelastic_with_fallback"):
            raise ValueError(
                f"contact_model {self.contact_model!r} unknown; "
                "use point or hydroelastic_with_fallback"
            )
        if self.base not in ("welded", "floating", "arm"):
            raise ValueError(f"base {self.base!r} unknown; use welded, floating or arm")
        if not (np.isfinite(self.point_contact_stiffness) and self.point_contact_stiffness > 0):
            raise ValueError(
                f"point_contact_stiffness={self.point_contact_stiffness} must be positive"
            )
        if len(self.arm_q0) != 7:
            raise ValueError(f"arm_q0 has {len(self.arm_q0)} values; the arm has 7 joints")
        for obj in self.objects:
            obj.spec()


def load_station_config(
    path: Path | None = None, overrides: str | None = None
) -> HandStationConfig:
    """Loads a HandStationConfig from a YAML file then YAML overrides; unknown keys are errors."""
    config = load_config(HandStationConfig, path, overrides, "station config")
    config.validate()
    return config


class BodyPoseSelector(LeafSystem):
    """Outputs one body's pose from the plant's `body_poses` port (abstract RigidTransform)."""

    def __init__(self, body_index: BodyIndex, port_name: str = "X_WB"):
        super().__init__()
        self._index = int(body_index)
        self.body_poses_input = self.DeclareAbstractInputPort(
            "body_poses", AbstractValue.Make([RigidTransform()])
        )
        self.pose_output = self.DeclareAbstractOutputPort(
            port_name,
            lambda: AbstractValue.Make(RigidTransform()),
            lambda c, o: o.set_value(self.body_poses_input.Eval(c)[self._index]),
        )


@dataclass
class StationHandles:
    """What a user of the station needs beyond its ports: plant, instances, subsystems."""

    plant: MultibodyPlant
    scene_graph: SceneGraph
    hand: ModelInstanceIndex
    objects: list[ModelInstanceIndex]
    object_bodies: list[BodyIndex]
    object_specs: list[ObjectSpec]
    hand_bodies: set[BodyIndex]
    hand_joint_names: list[str]
    impedance: ImpedanceController
    sensor: JointSensor
    arm: ModelInstanceIndex | None = None


def check_contact_approximation(name: str) -> str:
    """`name` if it is one of Drake's implicit discrete contact approximations, else a clear
    error naming it."""
    known = ("sap", "lagged", "similar")
    if name not in known:
        raise ValueError(f"discrete_contact_approximation {name!r} unknown; use {', '.join(known)}")
    return name


def set_contact_properties(
    plant: MultibodyPlant,
    scene_graph: SceneGraph,
    instance,
    mu: float,
    stiffness: float,
    scene_graph_context: Context | None = None,
) -> None:
    """Sets Coulomb friction and point-contact stiffness of every geometry of `instance`.

    With `scene_graph_context`, only that Context's copy of the geometry model changes (for
    per-episode domain randomisation); otherwise SceneGraph's model does.
    """
    inspector = scene_graph.model_inspector()

    for body_index in plant.GetBodyIndices(instance):
        for geometry_id in plant.GetCollisionGeometriesForBody(plant.get_body(body_index)):
            props = ProximityProperties(inspector.GetProximityProperties(geometry_id))
            friction = CoulombFriction(mu, mu)
            for name, value in (
                ("coulomb_friction", friction),
                ("point_contact_stiffness", stiffness),
            ):
                if props.HasProperty("material", name):
                    props.UpdateProperty("material", name, value)
                else:
                    props.AddProperty("material", name, value)
            if scene_graph_context is None:
                scene_graph.AssignRole(
                    plant.get_source_id(), geometry_id, props, RoleAssign.kReplace
                )
            else:
                scene_graph.AssignRole(
                    scene_graph_context,
                    plant.get_source_id(),
                    geometry_id,
                    props,
                    RoleAssign.kReplace,
                )


def add_hand_impedance(
    builder: DiagramBuilder,
    plant: MultibodyPlant,
    hand: ModelInstanceIndex,
    gains: ImpedanceConfig,
    gravity_forces: OutputPort,
    name: str = "hand_impedance",
) -> ImpedanceController:
    """Adds the hand's `ImpedanceController` (each passive distal joint driven with its
    middle joint) and connects it to the plant and to the plant's gravity feed-forward
    (`add_gravity_compensation`); its `q_desired` input is left to the caller."""
    controller = ImpedanceController(
        plant,
        hand,
        gains.gravity_compensation,
        coupled_joints={f"{f}_distal": f"{f}_middle" for f in FINGER_NAMES},
    )
    return connect_impedance(builder, plant, hand, controller, gravity_forces, name)


def add_hand_station_to_builder(
    builder: DiagramBuilder, config: HandStationConfig, *, prefix: str = ""
) -> StationHandles:
    """Adds the station's plant and systems to `builder` (ports not exported)."""
    config.validate()
    plant, scene_graph = AddMultibodyPlant(
        MultibodyPlantConfig(
            time_step=config.time_step,
            contact_model=config.contact_model,
            discrete_contact_approximation=check_contact_approximation(
                config.discrete_contact_approximation
            ),
            sap_near_rigid_threshold=config.sap_near_rigid_threshold,
        ),
        builder,
    )
    if not config.gravity:
        plant.mutable_gravity_field().set_gravity_vector([0, 0, 0])
    parser = Parser(plant)
    ConfigureParser(parser)
    (hand,) = parser.AddModels(url=HAND_URL)
    arm = None
    X_WH = config.X_WH.GetDeterministicValue()
    if config.base == "arm":
        (arm,) = parser.AddModels(url=ARM_URL)
        plant.WeldFrames(
            plant.world_frame(),
            plant.GetFrameByName("iiwa_link_0", arm),
            config.X_WArm.GetDeterministicValue(),
        )
        plant.WeldFrames(
            plant.GetFrameByName("iiwa_flange", arm), plant.GetFrameByName("hand_base", hand)
        )
        configure_pd_actuators(plant, arm, config.arm_impedance)
    elif config.base == "welded":
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("hand_base", hand), X_WH)
    configure_pd_actuators(plant, hand, config.impedance)
    if config.table:
        (table,) = parser.AddModels(url=TABLE_URL)
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("table_top", table))
    objects, object_bodies, specs = [], [], []
    for i, obj in enumerate(config.objects):
        spec = obj.spec()
        instance = add_object(parser, spec, model_name=f"object_{i}_{spec.name}")
        objects.append(instance)
        object_bodies.append(plant.GetBodyByName("object", instance).index())
        specs.append(spec)
    # Contact properties are read by the plant at Finalize: assign them before.
    set_contact_properties(
        plant, scene_graph, hand, config.hand_friction, config.point_contact_stiffness
    )
    for obj, instance in zip(config.objects, objects, strict=False):
        set_contact_properties(
            plant, scene_graph, instance, obj.friction, config.point_contact_stiffness
        )
    plant.Finalize()

    joint_names = actuator_joint_names(plant, hand)
    if joint_names != actuated_joint_names():
        raise RuntimeError(
            f"hand actuator order {joint_names} differs from {actuated_joint_names()}"
        )
    hand_bodies = set(plant.GetBodyIndices(hand))

    gravity_forces = add_gravity_compensation(builder, plant, f"{prefix}gravity_compensation")
    impedance = add_hand_impedance(
        builder, plant, hand, config.impedance, gravity_forces, f"{prefix}hand_impedance"
    )

    # Selects the 12 actuated joints' (q, v) from the full plant state.
    joints = [plant.GetJointByName(n, hand) for n in joint_names]
    nq, nv = plant.num_positions(), plant.num_velocities()
    S = np.zeros((2 * NUM_HAND_JOINTS, nq + nv))
    for k, j in enumerate(joints):
        S[k, j.position_start()] = 1.0
        S[NUM_HAND_JOINTS + k, nq + j.velocity_start()] = 1.0
    hand_state = builder.AddNamedSystem(f"{prefix}hand_state_selector", MatrixGain(S))
    builder.Connect(plant.get_state_output_port(), hand_state.get_input_port())
    hand_q = builder.AddNamedSystem(f"{prefix}hand_q_selector", MatrixGain(S[:NUM_HAND_JOINTS]))
    builder.Connect(plant.get_state_output_port(), hand_q.get_input_port())

    sensor = builder.AddNamedSystem(
        f"{prefix}hand_sensor", JointSensor(NUM_HAND_JOINTS, config.sensors)
    )
    builder.Connect(hand_q.get_output_port(), sensor.q_input)
    builder.Connect(plant.get_net_actuation_output_port(hand), sensor.tau_input)

    if arm is not None:
        connect_impedance(
            builder,
            plant,
            arm,
            ImpedanceController(plant, arm, config.arm_impedance.gravity_compensation),
            gravity_forces,
            f"{prefix}arm_impedance",
        )
    return StationHandles(
        plant=plant,
        scene_graph=scene_graph,
        hand=hand,
        objects=objects,
        object_bodies=object_bodies,
        object_specs=specs,
        hand_bodies=hand_bodies,
        hand_joint_names=joint_names,
        impedance=impedance,
        sensor=sensor,
        arm=arm,
    )


def MakeHandStation(
    config: HandStationConfig, meshcat: Meshcat | None = None
) -> tuple[Diagram, StationHandles]:
    """Builds the HandStation Diagram with its ports exported under user-facing names."""
    builder = DiagramBuilder()
    h = add_hand_station_to_builder(builder, config)
    plant = h.plant
    hand_q_desired = builder.AddNamedSystem(
        "hand_q_desired_passthrough", PassThrough(NUM_HAND_JOINTS)
    )
    builder.Connect(hand_q_desired.get_output_port(), h.impedance.q_desired_input)
    builder.Connect(hand_q_desired.get_output_port(), h.sensor.q_desired_input)
    builder.ExportInput(hand_q_desired.get_input_port(), "hand_q_desired")
    builder.ExportInput(plant.get_applied_spatial_force_input_port(), "applied_spatial_force")
    builder.ExportOutput(h.sensor.q_measured_output, "hand_q_measured")
    builder.ExportOutput(h.sensor.q_desired_measured_output, "hand_q_desired_measured")
    builder.ExportOutput(h.sensor.tau_measured_output, "hand_tau_measured")
    builder.ExportOutput(h.sensor.history_output, "hand_history")
    builder.ExportOutput(
        builder.GetSubsystemByName("hand_state_selector").get_output_port(), "hand_state"
    )
    builder.ExportOutput(plant.get_net_actuation_output_port(h.hand), "hand_tau_applied")
    if h.objects:
        selector = builder.AddNamedSystem(
            "object_pose_selector", BodyPoseSelector(h.object_bodies[0], "object_pose")
        )
        builder.Connect(plant.get_body_poses_output_port(), selector.body_poses_input)
        builder.ExportOutput(selector.pose_output, "object_pose")
    builder.ExportOutput(plant.get_state_output_port(), "plant_state")
    builder.ExportOutput(plant.get_contact_results_output_port(), "contact_results")
    builder.ExportOutput(plant.get_body_poses_output_port(), "body_poses")
    builder.ExportOutput(h.scene_graph.get_query_output_port(), "query_object")
    if h.arm is not None:
        arm_impedance = builder.GetSubsystemByName("arm_impedance")
        builder.ExportInput(arm_impedance.q_desired_input, "arm_q_desired")
        nq, nv = plant.num_positions(), plant.num_velocities()
        S = np.zeros((7, nq + nv))
        for k, name in enumerate(arm_joint_names()):
            S[k, plant.GetJointByName(name, h.arm).position_start()] = 1.0
        arm_q = builder.AddNamedSystem("arm_q_selector", MatrixGain(S))
        builder.Connect(plant.get_state_output_port(), arm_q.get_input_port())
        builder.ExportOutput(arm_q.get_output_port(), "arm_q_measured")
    if meshcat is not None:
        MeshcatVisualizer.AddToBuilder(
            builder, h.scene_graph, meshcat, MeshcatVisualizerParams(role=Role.kIllustration)
        )
    diagram = builder.Build()
    diagram.set_name("hand_station")
    return diagram, h
