"""Joint impedance control of the hand (and the arm) through Drake's implicit PD actuators."""

from dataclasses import dataclass

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JointActuatorIndex, ModelInstanceIndex, PdControllerGains
from pydrake.systems.framework import BasicVector, Context, LeafSystem


@dataclass
class ImpedanceConfig:
    """Joint impedance tau = Kp (q_d - q) - Kd qdot + tau_g, saturated at the torque limit."""

    kp: float = 5.0  # [Nm/rad] stiffness (REFERENCE section 3, ICRA23)
    kd: float = 0.36  # [Nms/rad] damping
    torque_limit: float = 1.0  # [Nm] per joint
    gravity_compensation: bool = True  # feed forward the links' gravity torques

    def __post_init__(self) -> None:
        for name in ("kp", "kd", "torque_limit"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"impedance {name}={value} must be positive and finite")


def configure_pd_actuators(
    plant: MultibodyPlant, instance: ModelInstanceIndex, kp: float, kd: float, torque_limit: float
) -> None:
    """Gives every actuator of `instance` PD gains and an effort limit (before Finalize)."""
    # GetJointActuatorIndices(instance) is only populated at Finalize, so scan all.
    for i in range(plant.num_actuators()):
        actuator = plant.get_mutable_joint_actuator(JointActuatorIndex(i))
        if actuator.model_instance() != instance:
            continue
        actuator.set_controller_gains(PdControllerGains(p=kp, d=kd))
        actuator.set_effort_limit(torque_limit)


class ImpedanceController(LeafSystem):
    """Turns joint targets into the inputs of Drake's implicit PD actuators.

    The stiffness and damping act inside the SAP solver (the plant's desired-state port),
    not as an explicit torque: the distal links weigh 25 g, and an explicit
    Kd = 0.36 Nms/rad on their inertia is unstable at any step above a few microseconds,
    whereas the implicit PD is stable at the 10 ms step. Drake clamps the total actuation,
    PD plus feed-forward, at each actuator's effort limit, so torques saturate as on the
    real hand. This system clips the targets to the joint limits and, when enabled,
    computes the gravity feed-forward; the passive coupled distal joint's gravity torque is
    added to the middle joint that drives it.

    Input ports:
        q_desired: targets of the instance's actuated joints (actuator order).
        plant_state: the full plant state, for gravity compensation.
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
        self._plant = plant
        self._plant_context = plant.CreateDefaultContext()  # scratch for gravity terms
        self._gravity_compensation = gravity_compensation
        actuators = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices(instance)]
        self._num_actuated = len(actuators)
        joints = [a.joint() for a in actuators]
        self._lower = np.array([j.position_lower_limits()[0] for j in joints])
        self._upper = np.array([j.position_upper_limits()[0] for j in joints])
        # Generalized-velocity indices whose gravity torque each actuator must carry.
        self._carried_dofs: list[list[int]] = []
        coupled_joints = coupled_joints or {}
        for joint in joints:
            dofs = [joint.velocity_start()]
            for follower, leader in coupled_joints.items():
                if leader == joint.name():
                    dofs.append(plant.GetJointByName(follower, instance).velocity_start())
            self._carried_dofs.append(dofs)
        self.q_desired_input = self.DeclareVectorInputPort("q_desired", self._num_actuated)
        self.plant_state_input = self.DeclareVectorInputPort(
            "plant_state", plant.num_multibody_states()
        )
        self.desired_state_output = self.DeclareVectorOutputPort(
            "desired_state", 2 * self._num_actuated, self._calc_desired_state
        )
        self.feedforward_torque_output = self.DeclareVectorOutputPort(
            "feedforward_torque", self._num_actuated, self._calc_feedforward
        )

    @property
    def num_actuated(self) -> int:
        return self._num_actuated

    def _calc_desired_state(self, context: Context, output: BasicVector) -> None:
        q_d = self.q_desired_input.Eval(context)
        if not np.all(np.isfinite(q_d)):
            raise ValueError(f"q_desired contains non-finite values: {q_d}")
        q_d = np.clip(q_d, self._lower, self._upper)
        output.SetFromVector(np.concatenate([q_d, np.zeros(self._num_actuated)]))

    def _calc_feedforward(self, context: Context, output: BasicVector) -> None:
        if not self._gravity_compensation:
            output.SetFromVector(np.zeros(self._num_actuated))
            return
        self._plant.SetPositionsAndVelocities(
            self._plant_context, self.plant_state_input.Eval(context)
        )
        # tau_g is the generalized gravity force; compensation applies its negative.
        tau_g = self._plant.CalcGravityGeneralizedForces(self._plant_context)
        output.SetFromVector(np.array([-tau_g[dofs].sum() for dofs in self._carried_dofs]))


def actuator_joint_names(plant: MultibodyPlant, instance: ModelInstanceIndex) -> list[str]:
    """Names of the actuated joints of `instance` in actuator order."""
    return [
        plant.get_joint_actuator(JointActuatorIndex(int(i))).joint().name()
        for i in plant.GetJointActuatorIndices(instance)
    ]
