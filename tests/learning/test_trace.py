"""The grip trace: a hand holding still carries the object's weight, and the trace's files
and errors are what the command promises."""

import json

import numpy as np
import pytest
from pydrake.common.eigen_geometry import Quaternion
from pydrake.geometry import Meshcat

from drake_dex.cli import main
from drake_dex.geometry import rotation_distance
from drake_dex.learning.inhand_env import InHandEnv, InHandEnvConfig
from drake_dex.learning.replay import TrialReplay
from drake_dex.learning.trace import MAX_TRACE_TRIALS, QUANTITIES, step_quartiles, trace_trials


@pytest.fixture(scope="module")
def held_replay():
    return TrialReplay()


@pytest.fixture(scope="module")
def held_trace(tiny_agent, held_replay):
    """Two trials of the tiny agent's cuboid (0.5 s each) with the grasp's targets held,
    recorded in `held_replay`."""
    return trace_trials(
        str(tiny_agent), 2, seed=0, policy="hold-still", progress=False, replay=held_replay
    )


def test_a_hand_holding_still_carries_the_weight_and_keeps_the_object(held_trace):
    assert set(held_trace.outcome) <= {"kept", "success"}
    steps = held_trace.steps
    assert set(steps) == set(QUANTITIES)
    assert steps["goal_error_rad"].shape == (2, len(held_trace.time_s))
    np.testing.assert_allclose(held_trace.time_s[:2], [0.05, 0.10])
    # Quasi-static hold: the contact forces on the object sum to its weight.
    settled = steps["net_force_over_weight"][:, 4:]
    settled = settled[np.isfinite(settled)]
    assert np.median(settled) == pytest.approx(1.0, abs=0.1)
    links = steps["links_in_contact"][:, 4:]
    assert np.all(links[np.isfinite(links)] >= 2)
    # The object sags onto the fingers by millimetres, then comes to rest.
    slip = steps["slip_m"][:, :-1]  # (the last step has no sample once the trial ended)
    assert np.nanmax(slip) < 0.015
    assert np.all(np.abs(slip[:, -1] - slip[:, -2]) < 3e-4)
    # What the tactile estimate makes of the slip differs from it by at most the estimate's
    # position error now and the vision estimate's at the start (millimetres on a resting cuboid).
    estimated = steps["estimated_slip_m"][:, :-1]
    error = steps["estimator_position_error_m"][:, :-1]
    assert np.all(error >= 0) and np.all(np.isfinite(estimated))
    assert np.all(np.abs(estimated - slip) <= error + 0.005)
    # No tracker: the friction taken is the middle of the range [0.7, 1.1], 0.2 at most off.
    friction_error = steps["friction_error"][:, :-1]
    assert np.all((0 <= friction_error) & (friction_error <= 0.2))
    assert np.ptp(friction_error, axis=1) == pytest.approx(0.0)  # the episode's, all along
    # Holding the targets: no wind-up, and the goal stays about where it was. The fingers settle
    # into the compliant contacts, closer to their targets than the planned grasp.
    squeeze = steps["squeeze_rad"][:, :-1]
    np.testing.assert_allclose(squeeze[:, -1], squeeze[:, 4], rtol=0.1)
    assert np.all(squeeze[:, 4:] < held_trace.grasp_squeeze_rad[:, None])
    goal = steps["goal_error_rad"]
    assert np.nanmax(np.abs(goal - goal[:, :1])) < 0.2  # it settles, turning < 0.1 rad
    normal = steps["normal_force_n"][:, 4:]
    assert np.all(normal[np.isfinite(normal)] > 0)


def test_the_replay_shows_each_trial_as_traced_and_then_holds_it(held_trace, held_replay):
    frames = held_replay.frames
    assert len(frames) == len(held_trace.time_s) + 1  # the reset, then every step
    np.testing.assert_allclose([f.time for f in frames[1:]], held_trace.time_s)
    goal_error = held_trace.steps["goal_error_rad"]
    num_hand = 16  # 4 fingers x (proximal, knuckle, middle, distal)
    for k in range(2):
        traced = np.flatnonzero(np.isfinite(goal_error[k]))
        for t in traced[:: max(1, len(traced) // 4)]:
            # The replayed object's orientation is as far from the drawn goal as traced.
            wxyz = frames[t + 1].positions[k][num_hand : num_hand + 4]
            R_WO = Quaternion(wxyz / np.linalg.norm(wxyz)).rotation()
            R_WG = frames[t + 1].X_WG[k][:3, :3]
            assert rotation_distance(R_WO, R_WG) == pytest.approx(goal_error[k, t], abs=1e-6)
    meshcat = Meshcat()
    html = held_replay.html(meshcat)
    assert "<html" in html[:200].lower() and meshcat.HasPath("goals/1/x")


def test_a_copy_whose_trial_ended_stays_as_it_last_was():
    env = InHandEnv(InHandEnvConfig(num_copies=2, seed=0))
    env.reset(0)
    replay = TrialReplay()
    rng = np.random.default_rng(0)
    for running in ([True, True], [True, True], [True, False], [True, False]):
        replay.record(env, np.array(running))
        env.step(rng.uniform(-1.0, 1.0, (2, 12)))
    first, last = replay.frames[1], replay.frames[3]
    np.testing.assert_array_equal(last.positions[1], first.positions[1])
    np.testing.assert_array_equal(last.X_WE[1], first.X_WE[1])
    assert not np.array_equal(last.positions[0], first.positions[0])
    with pytest.raises(ValueError, match="one env"):
        replay.record(InHandEnv(InHandEnvConfig(num_copies=2, seed=0)), np.array([True, True]))


def test_the_plot_draws_a_lone_trial_and_the_quartiles_of_the_running_ones():
    nan = np.nan
    lone_alive, (low, median, high) = step_quartiles(np.array([[1.0, 2.0, nan]]))
    np.testing.assert_array_equal(lone_alive, [True, True, False])
    np.testing.assert_array_equal(median, [1.0, 2.0])
    np.testing.assert_array_equal(low, high)
    values = np.array([[0.0, 1.0, 5.0], [2.0, 3.0, nan], [4.0, nan, nan]])
    alive, (low, median, high) = step_quartiles(values)
    np.testing.assert_array_equal(alive, [True, True, False])  # one trial left at the last
    np.testing.assert_allclose(median, [2.0, 2.0])
    np.testing.assert_allclose(low, [1.0, 1.5])
    assert not step_quartiles(np.zeros((0, 3)))[0].any()


def test_the_trace_command_writes_its_files(tiny_agent, tmp_path):
    out = tmp_path / "trace"
    argv = ["inhand", "trace", "--agent", str(tiny_agent), "--trials", "2", "--seed", "1"]
    argv += ["--policy", "hold-still", "--out-dir", str(out), "--json", str(tmp_path / "t.json")]
    tracked = ["--model-tracking", "--tracking-particles", "4", "--vision-noise", "0", "0"]
    assert main([*argv, "--replay", *tracked]) == 0
    summary = json.loads((tmp_path / "t.json").read_text())
    assert summary["policy"] == "hold-still" and summary["protocol"] == "first_entry"
    assert summary["vision_noise"] == [0.0, 0.0]
    assert sum(summary[k]["trials"] for k in ("success", "kept", "dropped")) == 2
    header = (out / "trace.csv").read_text().splitlines()[0].split(",")
    assert header == ["trial", "outcome", "time_s", *QUANTITIES]
    table = np.genfromtxt(out / "trace.csv", delimiter=",", names=True, dtype=None)
    first = table[table["time_s"] == table["time_s"].min()]  # tracked from the true pose
    assert np.all(first["estimator_position_error_m"] < 1e-3)  # the model's physics: middle
    assert (out / "trace.png").stat().st_size > 0
    assert "<html" in (out / "replay.html").read_text()[:200].lower()


def test_bad_trace_inputs_give_clear_errors(tiny_agent):
    with pytest.raises(ValueError, match=f"trials=0 must be in 1..{MAX_TRACE_TRIALS}"):
        trace_trials(str(tiny_agent), 0, seed=0)
    with pytest.raises(ValueError, match="policy='wave'"):
        trace_trials(str(tiny_agent), 1, seed=0, policy="wave")
    with pytest.raises(ValueError, match="shape agent"):
        trace_trials("shapes", 1, seed=0)
