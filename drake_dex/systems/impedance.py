"""Joint impedance control of the hand (and the arm) through Drake's implicit PD actuators."""

from dataclasses import dataclass

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JointActuatorIndex, ModelInstanceIndex, PdControllerGains
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import (
    BasicVector,
    Context,
    Diagram,
    DiagramBuilder,
    LeafSystem,
    OutputPort,
)
from pydrake.systems.primitives import ConstantVectorSource, MatrixGain, Multiplexer


@dataclass
class ImpedanceConfig:
    """Joint impedance tau = Kp (q_d - q) - Kd qdot + tau_g, saturated at the torque limit."""

    kp: float = 5.0  # [Nm/rad] stiffness (REFERENCE section 3, ICRA23)
    kd: float = 0.36  # [Nms/rad] damping
    torque_limit: float = 1.0  # [Nm] per joint
    gravity_compensation: bool = True  # feed forward the links' gravity torques
    reflected_inertia: float = 0.0  # [kg m^2] motor and gear inertia seen at each joint

    def __post_init__(self) -> None:
        for name in ("kp", "kd", "torque_limit"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"impedance {name}={value} must be positive and finite")


def configure_pd_actuators(
    plant: MultibodyPlant, instance: ModelInstanceIndex, gains: ImpedanceConfig
) -> None:
    """Gives every actuator of `instance` the PD gains, effort limit and reflected rotor
    inertia of `gains` (before Finalize)."""
    # GetJointActuatorIndices(instance) is only populated at Finalize, so scan all.
    for i in range(plant.num_actuators()):
        actuator = plant.get_mutable_joint_actuator(JointActuatorIndex(i))
        if actuator.model_instance() != instance:
            continue
        actuator.set_controller_gains(PdControllerGains(p=gains.kp, d=gains.kd))
        actuator.set_effort_limit(gains.torque_limit)
        actuator.set_default_rotor_inertia(gains.reflected_inertia)
        actuator.set_default_gear_ratio(1.0)


class JointTargetLimiter(LeafSystem):
    """Clips joint targets to the joint limits and rejects non-finite targets.

    Its output depends only on its input, so Drake's cache recomputes it only when the
    targets change (at the policy rate), not at every plant step.
    """

    def __init__(self, lower: np.ndarray, upper: np.ndarray):
        super().__init__()
        self._lower, self._upper = np.asarray(lower, float), np.asarray(upper, float)
        self.q_desired_input = self.DeclareVectorInputPort("q_desired", len(lower))
        self.DeclareVectorOutputPort(
            "q_desired_clipped",
            len(lower),
            self._calc,
            prerequisites_of_calc={self.input_port_ticket(self.q_desired_input.get_index())},
        )

    def _calc(self, context: Context, output: BasicVector) -> None:
        q_d = self.q_desired_input.Eval(context)
        if not np.all(np.isfinite(q_d)):
            raise ValueError(f"q_desired must be finite; got {np.array2string(q_d, precision=4)}")
        output.SetFromVector(np.clip(q_d, self._lower, self._upper))


class ImpedanceController(Diagram):
    """Turns joint targets into the inputs of Drake's implicit PD actuators.

    The stiffness and damping act inside the SAP solver (the plant's desired-state port),
    not as an explicit torque: the distal links weigh 25 g, and an explicit
    Kd = 0.36 Nms/rad on their inertia is unstable at any step above a few microseconds,
    whereas the implicit PD is stable at the 10 ms step. Drake clamps the total actuation,
    PD plus feed-forward, at each actuator's effort limit, so torques saturate as on the
    real hand. This diagram clips the targets to the joint limits and, when enabled, maps
    the plant's gravity-compensation forces (from `add_gravity_compensation`, computed
    once per plant however many controllers share it) to the instance's actuators; the
    passive coupled distal joint's gravity torque is added to the middle joint that drives
    it. It is built from Drake's C++ primitives only: no Python runs per step.

    Input ports:
        q_desired: targets of the instance's actuated joints (actuator order).
        gravity_forces: the plant's generalized gravity-compensation forces (num_velocities);
            unused when gravity compensation is disabled.
    Output ports:
        desired_state: [q_d, 0] for `plant.get_desired_state_input_port(instance)`.
        feedforward_torque: gravity compensation (zeros when disabled), for the plant's
            actuation input of the instance.
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        instance: ModelInstanceIndex,
        gravity_compensation: bool,
        coupled_joints: dict[str, str] | None = None,
    ):
        super().__init__()
        actuators = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices(instance)]
        n = len(actuators)
        self._num_actuated = n
        joints = [a.joint() for a in actuators]
        lower = np.array([j.position_lower_limits()[0] for j in joints])
        upper = np.array([j.position_upper_limits()[0] for j in joints])
        builder = DiagramBuilder()
        clip = builder.AddNamedSystem("joint_target_limiter", JointTargetLimiter(lower, upper))
        mux = builder.AddNamedSystem("desired_state_mux", Multiplexer([n, n]))
        zero_velocity = builder.AddNamedSystem("zero_velocity", ConstantVectorSource(np.zeros(n)))
        builder.Connect(clip.get_output_port(), mux.get_input_port(0))
        builder.Connect(zero_velocity.get_output_port(), mux.get_input_port(1))
        builder.ExportInput(clip.get_input_port(), "q_desired")
        builder.ExportOutput(mux.get_output_port(), "desired_state")
        # Maps generalized forces to the actuators: each actuator carries its own joint
        # and the passive joints coupled to it.
        B = np.zeros((n, plant.num_velocities()))
        coupled_joints = coupled_joints or {}
        for k, joint in enumerate(joints):
            B[k, joint.velocity_start()] = 1.0
            for follower, leader in coupled_joints.items():
                if leader == joint.name():
                    B[k, plant.GetJointByName(follower, instance).velocity_start()] = 1.0
        to_actuators = builder.AddNamedSystem(
            "to_actuators", MatrixGain(B if gravity_compensation else np.zeros_like(B))
        )
        builder.ExportInput(to_actuators.get_input_port(), "gravity_forces")
        builder.ExportOutput(to_actuators.get_output_port(), "feedforward_torque")
        builder.BuildInto(self)
        self.q_desired_input = self.GetInputPort("q_desired")
        self.gravity_forces_input = self.GetInputPort("gravity_forces")
        self.desired_state_output = self.GetOutputPort("desired_state")
        self.feedforward_torque_output = self.GetOutputPort("feedforward_torque")

    @property
    def num_actuated(self) -> int:
        return self._num_actuated


def add_gravity_compensation(
    builder: DiagramBuilder, plant: MultibodyPlant, name: str = "gravity_compensation"
) -> OutputPort:
    """Adds Drake's InverseDynamics in gravity-compensation mode for the whole plant (once,
    for every `ImpedanceController` of it) and returns its generalized-force output."""
    gravity = builder.AddNamedSystem(
        name, InverseDynamics(plant, InverseDynamics.InverseDynamicsMode.kGravityCompensation)
    )
    builder.Connect(plant.get_state_output_port(), gravity.get_input_port_estimated_state())
    return gravity.get_output_port()


def connect_impedance(
    builder: DiagramBuilder,
    plant: MultibodyPlant,
    instance: ModelInstanceIndex,
    controller: ImpedanceController,
    gravity_forces: OutputPort,
    name: str,
) -> ImpedanceController:
    """Adds `controller` to `builder` as `name` and connects it to `instance`'s desired-state
    and actuation inputs and to the gravity feed-forward; returns it."""
    builder.AddNamedSystem(name, controller)
    builder.Connect(gravity_forces, controller.gravity_forces_input)
    builder.Connect(controller.desired_state_output, plant.get_desired_state_input_port(instance))
    builder.Connect(controller.feedforward_torque_output, plant.get_actuation_input_port(instance))
    return controller


def actuator_joint_names(plant: MultibodyPlant, instance: ModelInstanceIndex) -> list[str]:
    """Names of the actuated joints of `instance` in actuator order."""
    return [
        plant.get_joint_actuator(JointActuatorIndex(int(i))).joint().name()
        for i in plant.GetJointActuatorIndices(instance)
    ]
