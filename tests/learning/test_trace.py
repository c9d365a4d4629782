"""The grip trace: a hand holding still carries the object's weight, and the trace's files
and errors are what the command promises."""

import json

import numpy as np
import pytest

from drake_dex.cli import main
from drake_dex.learning.trace import MAX_TRACE_TRIALS, QUANTITIES, trace_trials


@pytest.fixture(scope="module")
def held_trace(tiny_agent):
    """Two trials of the tiny agent's cuboid (0.5 s each) with the grasp's targets held."""
    return trace_trials(str(tiny_agent), 2, seed=0, policy="hold-still", progress=False)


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
    # Holding the targets: no wind-up, and the goal stays about where it was. The fingers settle
    # into the compliant contacts, closer to their targets than the planned grasp.
    squeeze = steps["squeeze_rad"][:, :-1]
    np.testing.assert_allclose(squeeze[:, -1], squeeze[:, 4], rtol=0.1)
    assert np.all(squeeze[:, 4:] < held_trace.grasp_squeeze_rad[:, None])
    goal = steps["goal_error_rad"]
    assert np.nanmax(np.abs(goal - goal[:, :1])) < 0.2  # it settles, turning < 0.1 rad
    normal = steps["normal_force_n"][:, 4:]
    assert np.all(normal[np.isfinite(normal)] > 0)


def test_the_trace_command_writes_its_files(tiny_agent, tmp_path):
    out = tmp_path / "trace"
    argv = ["inhand", "trace", "--agent", str(tiny_agent), "--trials", "2", "--seed", "1"]
    argv += ["--policy", "hold-still", "--out-dir", str(out), "--json", str(tmp_path / "t.json")]
    assert main(argv) == 0
    summary = json.loads((tmp_path / "t.json").read_text())
    assert summary["policy"] == "hold-still" and summary["protocol"] == "first_entry"
    assert sum(summary[k]["trials"] for k in ("success", "kept", "dropped")) == 2
    header = (out / "trace.csv").read_text().splitlines()[0].split(",")
    assert header == ["trial", "outcome", "time_s", *QUANTITIES]
    assert (out / "trace.png").stat().st_size > 0


def test_bad_trace_inputs_give_clear_errors(tiny_agent):
    with pytest.raises(ValueError, match=f"trials=0 must be in 1..{MAX_TRACE_TRIALS}"):
        trace_trials(str(tiny_agent), 0, seed=0)
    with pytest.raises(ValueError, match="policy='wave'"):
        trace_trials(str(tiny_agent), 1, seed=0, policy="wave")
    with pytest.raises(ValueError, match="shape agent"):
        trace_trials("shapes", 1, seed=0)
