"""Joint impedance through Drake's implicit PD actuators: tracking, saturation, coupling."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_dex.hold import HoldScenario, run_hold
from drake_dex.systems.hand_station import HandStationConfig, MakeHandStation


def _free_hand(gravity_compensation=True):
    config = HandStationConfig(objects=[])
    config.impedance.gravity_compensation = gravity_compensation
    station, h = MakeHandStation(config)
    simulator = Simulator(station)
    return station, h, simulator


def test_step_without_contact_settles_on_target():
    station, h, simulator = _free_hand()
    context = simulator.get_mutable_context()
    q_target = np.tile([0.2, 0.6, 0.8], 4)
    station.GetInputPort("hand_q_desired").FixValue(context, q_target)
    simulator.AdvanceTo(2.0)
    q = station.GetOutputPort("hand_state").Eval(context)[:12]
    # With gravity compensated, the only steady-state error is the solver's tolerance.
    np.testing.assert_allclose(q, q_target, atol=2e-3)


def test_without_gravity_compensation_the_fingers_sag_by_tau_g_over_kp():
    station, h, simulator = _free_hand(gravity_compensation=False)
    context = simulator.get_mutable_context()
    q_target = np.tile([0.0, 0.6, 0.8], 4)
    station.GetInputPort("hand_q_desired").FixValue(context, q_target)
    simulator.AdvanceTo(2.0)
    q = station.GetOutputPort("hand_state").Eval(context)[:12]
    tau = station.GetOutputPort("hand_tau_applied").Eval(context)
    # Static equilibrium of a spring: the error is the gravity torque over Kp.
    np.testing.assert_allclose(q - q_target, -tau / 5.0, atol=1e-4)
    assert np.max(np.abs(q - q_target)) > 5e-3  # gravity does load the joints


def test_coupler_holds_distal_equal_middle_while_moving():
    station, h, simulator = _free_hand()
    context = simulator.get_mutable_context()
    plant_context = h.plant.GetMyContextFromRoot(context)
    station.GetInputPort("hand_q_desired").FixValue(context, np.tile([0.3, 1.2, 1.5], 4))
    worst = 0.0
    for k in range(1, 40):
        simulator.AdvanceTo(0.01 * k)
        for f in ("f1", "f2", "f3", "f4"):
            middle = h.plant.GetJointByName(f"{f}_middle", h.hand).get_angle(plant_context)
            distal = h.plant.GetJointByName(f"{f}_distal", h.hand).get_angle(plant_context)
            worst = max(worst, abs(distal - middle))
    middle = h.plant.GetJointByName("f1_middle", h.hand).get_angle(plant_context)
    assert middle > 0.5  # the finger did move
    assert worst < 1e-3


def test_blocked_finger_saturates_at_torque_limit():
    # Targets 0.5 rad inside the object ask for Kp * 0.5 = 2.5 Nm; the actuators stop at 1 Nm.
    result = run_hold(HoldScenario(duration=0.5, squeeze=0.5, contact_log_period=0.0))
    assert result.fingers_in_contact == 4
    knuckles = result.tau_applied_final[1::3]
    np.testing.assert_allclose(np.abs(knuckles), 1.0, atol=1e-9)
    assert np.all(np.abs(result.tau_applied_final) <= 1.0 + 1e-9)


def test_bad_impedance_values_are_named():
    from drake_dex.systems.impedance import ImpedanceConfig

    with pytest.raises(ValueError, match="kp=-1"):
        ImpedanceConfig(kp=-1.0)


def test_one_gravity_compensation_serves_every_hand_of_a_plant():
    """Two hands in one plant, tilted differently so their gravity torques differ, share one
    gravity feed-forward: each must still hold its own targets (a controller fed the other
    hand's, or the whole plant's unmapped, forces sags by tau_g / Kp)."""
    from pydrake.math import RigidTransform, RollPitchYaw
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
    from pydrake.systems.framework import DiagramBuilder

    from drake_dex.assets import HAND_URL, ConfigureParser
    from drake_dex.systems.hand_station import add_hand_impedance
    from drake_dex.systems.impedance import (
        ImpedanceConfig,
        add_gravity_compensation,
        configure_pd_actuators,
    )

    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(
        MultibodyPlantConfig(time_step=0.01, discrete_contact_approximation="sap"), builder
    )
    parser = Parser(plant)
    ConfigureParser(parser)
    parser.SetAutoRenaming(True)
    gains = ImpedanceConfig()
    hands = []
    for k, rpy in enumerate([(np.pi, 0.0, 0.0), (0.0, np.pi / 2, 0.0)]):
        (hand,) = parser.AddModels(url=HAND_URL)
        plant.WeldFrames(
            plant.world_frame(),
            plant.GetFrameByName("hand_base", hand),
            RigidTransform(RollPitchYaw(*rpy), [k * 1.0, 0.0, 0.0]),
        )
        configure_pd_actuators(plant, hand, gains)
        hands.append(hand)
    plant.Finalize()
    gravity_forces = add_gravity_compensation(builder, plant)
    ports = [
        builder.ExportInput(
            add_hand_impedance(
                builder, plant, hand, gains, gravity_forces, f"impedance_{k}"
            ).q_desired_input
        )
        for k, hand in enumerate(hands)
    ]
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    q_target = np.tile([0.2, 0.6, 0.8], 4)
    for port in ports:
        diagram.get_input_port(port).FixValue(context, q_target)
    simulator.AdvanceTo(2.0)
    plant_context = plant.GetMyContextFromRoot(context)
    for hand in hands:
        q = plant.GetPositions(plant_context, hand)
        actuated = np.concatenate([q[4 * f : 4 * f + 3] for f in range(4)])
        np.testing.assert_allclose(actuated, q_target, atol=2e-3)
