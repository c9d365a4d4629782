"""Joint sensing: 60 Hz sample-and-hold with a 0.1 s history and seeded noise."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import AffineSystem

from drake_dex.systems.sensing import JointSensor, SensorConfig


def _sensor_on_ramp(config: SensorConfig):
    """A sensor whose true joint angle is q(t) = t (every joint), targets q_d = 2 t."""

    builder = DiagramBuilder()
    sensor = builder.AddSystem(JointSensor(2, config))
    # A clock: xdot = 1, x(0) = 0, output y = [x, x] and [2x, 2x].
    clock = builder.AddSystem(
        AffineSystem(
            A=[[0.0]], B=np.zeros((1, 0)), f0=[1.0], C=[[1.0], [1.0]], D=np.zeros((2, 0)), y0=[0, 0]
        )
    )
    double = builder.AddSystem(
        AffineSystem(
            A=np.zeros((0, 0)),
            B=np.zeros((0, 2)),
            f0=np.zeros(0),
            C=np.zeros((2, 0)),
            D=2 * np.eye(2),
            y0=[0, 0],
        )
    )
    builder.Connect(clock.get_output_port(), sensor.q_input)
    builder.Connect(clock.get_output_port(), double.get_input_port())
    builder.Connect(double.get_output_port(), sensor.q_desired_input)
    builder.Connect(clock.get_output_port(), sensor.tau_input)
    diagram = builder.Build()
    return diagram, sensor


def test_samples_arrive_at_60_hz_and_hold_between():
    diagram, sensor = _sensor_on_ramp(SensorConfig())
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    sensor_context = sensor.GetMyContextFromRoot(context)
    for t in [0.005, 0.105, 0.51, 0.999]:  # away from exact multiples of 1/60 s
        simulator.AdvanceTo(t)
        q = sensor.q_measured_output.Eval(sensor_context)
        # Sample-and-hold: the reading is the ramp at the last multiple of 1/60 s.
        expected = np.floor(t * 60 + 1e-9) / 60
        np.testing.assert_allclose(q, expected, atol=1e-9)


def test_history_stacks_six_samples_oldest_first():
    diagram, sensor = _sensor_on_ramp(SensorConfig())
    simulator = Simulator(diagram)
    simulator.AdvanceTo(0.51)
    z = sensor.history_output.Eval(sensor.GetMyContextFromRoot(simulator.get_context())).reshape(
        6, 4
    )
    last = np.floor(0.51 * 60) / 60
    sample_times = last - (5 - np.arange(6)) / 60  # 0.1 s window at 60 Hz
    np.testing.assert_allclose(z[:, 0], sample_times, atol=1e-9)  # q
    np.testing.assert_allclose(z[:, 2], 2 * sample_times, atol=1e-9)  # q_d


def test_noise_has_configured_std_and_replays_with_the_seed():
    def readings(seed):
        diagram, sensor = _sensor_on_ramp(SensorConfig(q_noise_std=0.01, seed=seed))
        simulator = Simulator(diagram)
        out = []
        for k in range(1, 400):
            simulator.AdvanceTo(k / 60 + 1e-4)
            q = sensor.q_measured_output.Eval(sensor.GetMyContextFromRoot(simulator.get_context()))
            out.append(q - np.floor((k / 60 + 1e-4) * 60 + 1e-9) / 60)
        return np.array(out)

    a, b, c = readings(1), readings(1), readings(2)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    assert np.std(a) == pytest.approx(0.01, rel=0.1)


def test_bad_sensor_config_is_named():
    with pytest.raises(ValueError, match="rate_hz=-60"):
        SensorConfig(rate_hz=-60.0)
    with pytest.raises(ValueError, match="q_noise_std=-0.1"):
        SensorConfig(q_noise_std=-0.1)
