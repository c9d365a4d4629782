"""The in-grasp reach: its walk ends where it says, its step bounds bind, and the command
runs the eval's trials."""

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from drake_dex.cli import main
from drake_dex.geometry import rotation_distance
from drake_dex.learning.in_grasp_reach import InGraspReach, ReachConfig
from drake_dex.objects import get_object
from drake_dex.planning.grasp import load_grasps


@pytest.fixture(scope="module")
def grasp():
    return load_grasps("models/grasps/cuboid_fingertips.npz", stable_only=True)[0]


def turned(grasp, angle: float, axis=(1.0, 0.0, 0.0)) -> np.ndarray:
    """The grasp's object orientation turned by `angle` about `axis` (in O)."""
    return grasp.X_HO.rotation().matrix() @ Rotation.from_rotvec(angle * np.array(axis)).as_matrix()


def test_a_goal_within_the_success_angle_needs_no_turn(grasp):
    reach = InGraspReach(get_object("cuboid")).reach(grasp, turned(grasp, 0.3))
    assert reach.reached and reach.needed_rad == 0.0 and reach.turned_rad == 0.0


@pytest.mark.parametrize("contacts", ["slide", "fixed"])
def test_the_walk_ends_at_the_orientation_it_reports(grasp, contacts):
    R_HG = turned(grasp, 0.8)
    reach = InGraspReach(get_object("cuboid"), ReachConfig(contacts=contacts)).reach(grasp, R_HG)
    assert reach.needed_rad == pytest.approx(0.4)
    assert reach.reached and reach.turned_rad == pytest.approx(0.4)
    # The object ends within the success angle of the goal, 0.4 rad from where it started.
    R_HO = reach.X_HO[:3, :3]
    assert rotation_distance(R_HO, R_HG) == pytest.approx(0.4, abs=2e-3)
    assert rotation_distance(R_HO, grasp.X_HO.rotation().matrix()) == pytest.approx(0.4, abs=2e-3)


def test_the_step_bound_binds(grasp):
    R_HG = turned(grasp, 0.8)
    # Joints that may not move cannot turn the object at all.
    frozen = InGraspReach(get_object("cuboid"), ReachConfig(max_joint_step=1e-4))
    stuck = frozen.reach(grasp, R_HG)
    assert not stuck.reached and stuck.turned_rad == 0.0


SAMPLE_FLAGS = [
    "--sample",
    "--sample-sequences",
    "5",
    "--sample-horizon",
    "2",
    "--sample-terminal-cost",
    "--sample-exact-contact",
    "--sample-elites",
    "3",
    "--sample-no-warm-start",
    "--sample-knots",
    "1",
    "--sample-gaits",
    "2",
    "--sample-noise",
    "0.5",
    "--sample-position-cost",
    "5",
    "--sample-model-time-step",
    "0.025",
    "--vision-noise",
    "0.001",
    "0.01",
]


@pytest.mark.parametrize("flags, prefix", [(["--follow"], "followed"), (SAMPLE_FLAGS, "sampled")])
def test_the_reach_command_runs_a_privileged_policy_in_simulation(
    tiny_agent, tmp_path, flags, prefix
):
    argv = ["inhand", "reach", "--agent", str(tiny_agent), "--trials", "2", "--workers", "1"]
    argv += ["--goal-angles", "0.4", "0.6", *flags]
    assert (
        main([*argv, "--json", str(tmp_path / "r.json"), "--trials-csv", str(tmp_path / "r.csv")])
        == 0
    )
    summary = json.loads((tmp_path / "r.json").read_text())
    table = np.genfromtxt(tmp_path / "r.csv", delimiter=",", names=True)
    assert summary[f"{prefix}_success_rate"] == pytest.approx(table[f"{prefix}_success"].mean())
    assert summary[f"{prefix}_drop_rate"] == pytest.approx(table[f"{prefix}_drop"].mean())
    assert sum(row["trials"] for row in summary[f"{prefix}_by_goal_angle"]) == 2
    if prefix == "sampled":  # the planner ran with the settings asked for
        assert summary["sampling_config"]["samples"] == 5
        assert summary["sampling_config"]["horizon"] == 2
        assert summary["sampling_config"]["terminal_cost"] is True
        assert summary["sampling_config"]["exact_contact"] is True
        assert summary["sampling_config"]["elites"] == 3
        assert summary["sampling_config"]["warm_start"] is False
        assert summary["sampling_config"]["knots"] == 1
        assert summary["sampling_config"]["gaits"] == 2
        assert summary["sampling_config"]["noise"] == 0.5
        assert summary["sampling_config"]["position_cost"] == 5.0
        assert summary["sampling_config"]["model_time_step"] == 0.025
        assert summary["sampled_vision_noise"] == [0.001, 0.01]


def test_the_reach_command_runs_the_eval_trials(tiny_agent, tmp_path, capsys):
    argv = ["inhand", "reach", "--agent", str(tiny_agent), "--trials", "3", "--workers", "1"]
    argv += ["--goal-angles", "0.4", "0.8", "--json", str(tmp_path / "r.json")]
    assert main([*argv, "--trials-csv", str(tmp_path / "r.csv")]) == 0
    summary = json.loads((tmp_path / "r.json").read_text())
    table = np.genfromtxt(tmp_path / "r.csv", delimiter=",", names=True)
    assert len(table) == 3 and summary["trials"] == 3
    assert summary["reachable_rate"] == pytest.approx(table["reachable"].mean())
    assert np.all((table["goal_angle_rad"] >= 0.4) & (table["goal_angle_rad"] <= 0.8))
    assert sum(row["trials"] for row in summary["by_goal_angle"]) == 3
    # The first 2 of the 3 trials are the full run's first 2 rows.
    first = [*argv[:8], "--first-trials", "2", "--goal-angles", "0.4", "0.8"]
    assert main([*first, "--trials-csv", str(tmp_path / "first.csv")]) == 0
    prefix = np.genfromtxt(tmp_path / "first.csv", delimiter=",", names=True)
    assert len(prefix) == 2 and np.array_equal(prefix, table[:2])
    assert main([*first[:6], "--first-trials", "4"]) == 2
    assert "first_trials=4 must be in 1..trials=3" in capsys.readouterr().err
    both = ["--sample", "--sample-exact-contact", "--sample-friction-estimate"]
    assert main([*argv[:6], *both]) == 2
    assert "friction_estimate=True and exact_contact=True" in capsys.readouterr().err
    assert main(["inhand", "reach", "--agent", str(tiny_agent), "--trials", "0"]) == 2
    assert "trials must be at least 1; got 0" in capsys.readouterr().err
    assert main(["inhand", "eval", "--agent", str(tiny_agent), "--chunk-size", "0"]) == 2
    assert "chunk_size must be at least 1; got 0" in capsys.readouterr().err
    assert "followed_success_rate" not in summary
    with pytest.raises(ValueError, match=r"ReachConfig.step=0.0 must be positive"):
        ReachConfig(step=0.0)
    with pytest.raises(ValueError, match=r"ReachConfig.contacts='glue'"):
        ReachConfig(contacts="glue")
