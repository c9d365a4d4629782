"""HandStation building: ports, the arm variant, and clear errors on bad input."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_dex.systems.hand_station import (
    HandStationConfig,
    MakeHandStation,
    ObjectConfig,
    load_station_config,
)


def test_ports_are_named_for_users():
    station, _ = MakeHandStation(HandStationConfig())
    inputs = {station.get_input_port(i).get_name() for i in range(station.num_input_ports())}
    outputs = {station.get_output_port(i).get_name() for i in range(station.num_output_ports())}
    assert inputs == {"hand_q_desired", "applied_spatial_force"}
    assert {
        "hand_q_measured",
        "hand_tau_measured",
        "object_pose",
        "contact_results",
        "hand_history",
        "hand_state",
    } <= outputs
    assert station.GetOutputPort("hand_history").size() == 6 * 24


def test_arm_station_holds_its_configuration():
    config = HandStationConfig(base="arm", objects=[])
    station, h = MakeHandStation(config)
    simulator = Simulator(station)
    context = simulator.get_mutable_context()
    q_arm = np.array(config.arm_q0)
    h.plant.SetPositions(h.plant.GetMyMutableContextFromRoot(context), h.arm, q_arm)
    station.GetInputPort("arm_q_desired").FixValue(context, q_arm)
    station.GetInputPort("hand_q_desired").FixValue(context, np.zeros(12))
    simulator.AdvanceTo(0.5)
    # Gravity compensation plus stiff PD: the arm stays where it is told.
    np.testing.assert_allclose(
        station.GetOutputPort("arm_q_measured").Eval(context), q_arm, atol=5e-3
    )


def test_yaml_config_round_trip(tmp_path):
    path = tmp_path / "station.yaml"
    path.write_text("time_step: 0.005\nobjects:\n  - name: sphere\n    mass: 0.2\n")
    config = load_station_config(path)
    assert config.time_step == 0.005
    assert config.objects[0].name == "sphere" and config.objects[0].mass == 0.2


def test_bad_inputs_raise_errors_naming_the_value(tmp_path):
    with pytest.raises(FileNotFoundError, match="missing.yaml"):
        load_station_config(tmp_path / "missing.yaml")
    with pytest.raises(ValueError, match="'cubiod' not found"):
        load_station_config(overrides="objects:\n  - name: cubiod\n")
    with pytest.raises(ValueError, match="mass=-0.3"):
        load_station_config(overrides="objects:\n  - name: cuboid\n    mass: -0.3\n")
    with pytest.raises(RuntimeError, match="unknown_key|not found|Unknown"):
        load_station_config(overrides="unknown_key: 1\n")
    station, _ = MakeHandStation(HandStationConfig(objects=[ObjectConfig()]))
    simulator = Simulator(station)
    context = simulator.get_mutable_context()
    station.GetInputPort("hand_q_desired").FixValue(context, np.full(12, np.nan))
    with pytest.raises(ValueError, match="q_desired must be finite"):
        simulator.AdvanceTo(0.02)
    with pytest.raises(RuntimeError, match="size=12 for input port 'hand_q_desired'"):
        station.GetInputPort("hand_q_desired").FixValue(context, np.zeros(5))


def test_floating_hand_base_is_a_free_body():
    station, h = MakeHandStation(HandStationConfig(base="floating", objects=[]))
    simulator = Simulator(station)
    context = simulator.get_mutable_context()
    plant_context = h.plant.GetMyMutableContextFromRoot(context)
    base = h.plant.GetBodyByName("hand_base", h.hand)
    station.GetInputPort("hand_q_desired").FixValue(context, np.zeros(12))
    z0 = h.plant.EvalBodyPoseInWorld(plant_context, base).translation()[2]
    simulator.AdvanceTo(0.2)
    z1 = h.plant.EvalBodyPoseInWorld(plant_context, base).translation()[2]
    # Nothing holds a floating base: it falls freely. The discrete plant (semi-implicit
    # Euler, 20 steps of 10 ms) falls g dt^2 n (n + 1) / 2 = 0.206 m, vs g t^2 / 2 = 0.196 m.
    # (Finger motion shifts the base slightly relative to the centre of mass.)
    assert z0 - z1 == pytest.approx(9.81 * 0.01**2 * 20 * 21 / 2, rel=1e-3)
