"""Experiments and evaluation run end to end on a tiny untrained agent (smoke tests), and
their statistics are the textbook ones."""

import importlib.util
import json

import numpy as np
import pytest

from drake_dex.cli import main
from drake_dex.geometry import rotation_distance
from drake_dex.learning.evaluation import draw_trials, mean_interval, wilson_interval
from drake_dex.planning.grasp import load_grasps
from drake_dex.scoring.experiments import pearson_with_ci


def test_strategies_and_correlation_commands_write_their_outputs(tiny_agent, tmp_path):
    out = tmp_path / "exp"
    assert (
        main(
            [
                "experiment",
                "strategies",
                "--agent",
                str(tiny_agent),
                "--objects",
                "cuboid",
                "--trials",
                "2",
                "--out",
                str(out),
                "--json",
                str(tmp_path / "s.json"),
            ]
        )
        == 0
    )
    result = json.loads((tmp_path / "s.json").read_text())
    assert set(result["strategies"]) == {
        "all",
        "most_robust",
        "highest_scoring",
        "highest_scoring_move_base",
        "lowest_scoring",
    }
    assert result["strategies"]["all"]["trials"] == 2 and result["protocol"] == "first_entry"
    for name in ("strategies.md", "strategies.csv", "strategies.png"):
        assert (out / name).stat().st_size > 0
    # One row per trial and strategy, agreeing with the rates; All against itself is 0.
    rows = (out / "strategies_trials.csv").read_text().splitlines()[1:]
    assert len(rows) == 5 * 2
    for strategy, stats in result["strategies"].items():
        successes = [int(r.split(",")[5]) for r in rows if r.split(",")[2] == strategy]
        assert np.mean(successes) == pytest.approx(stats["success_rate"])
    assert result["strategies"]["all"]["improvement_vs_all_pts_ci95"] == [0.0, 0.0]
    assert set(result["paired_differences"]) == {
        "highest_scoring - most_robust",
        "most_robust - all",
        "all - lowest_scoring",
        "highest_scoring_move_base - highest_scoring",
    }
    move_base = result["paired_differences"]["highest_scoring_move_base - highest_scoring"]
    rates = {s: stats["success_rate"] for s, stats in result["strategies"].items()}
    expected = 100 * (rates["highest_scoring_move_base"] - rates["highest_scoring"])
    assert move_base["pts"] == pytest.approx(expected)
    assert move_base["ci95"][0] <= move_base["pts"] <= move_base["ci95"][1]
    assert (
        main(
            [
                "experiment",
                "correlation",
                "--agent",
                str(tiny_agent),
                "--pairs",
                "4",
                "--repeats",
                "1",
                "--goals",
                "stratified",
                "--success-at-tau",
                "--out",
                str(out),
                "--json",
                str(tmp_path / "c.json"),
            ]
        )
        == 0
    )
    summary = json.loads((tmp_path / "c.json").read_text())
    assert summary["pairs"] == 4 and summary["goals"] == "stratified"
    assert summary["protocol"] == "at_tau"


def test_inhand_eval_command(tiny_agent, tmp_path):
    assert (
        main(
            [
                "inhand",
                "eval",
                "--agent",
                str(tiny_agent),
                "--trials",
                "2",
                "--success-at-tau",
                "--json",
                str(tmp_path / "e.json"),
                "--trials-csv",
                str(tmp_path / "e.csv"),
            ]
        )
        == 0
    )
    result = json.loads((tmp_path / "e.json").read_text())
    # The per-trial CSV holds what the summary's rates are made of.
    table = np.genfromtxt(tmp_path / "e.csv", delimiter=",", names=True)
    assert len(table) == 2
    for column, key in [
        ("agent_success", "success_rate"),
        ("agent_drop", "drop_rate"),
        ("hold_still_success", "hold_still_success_rate"),
        ("agent_at_tau_success", "success_at_tau_rate"),
        ("hold_still_at_tau_drop", None),
    ]:
        assert set(table[column]) <= {0.0, 1.0}
        if key:
            assert table[column].mean() == pytest.approx(result[key])
    errors = table["agent_estimator_error_rad"]
    assert np.median(errors) == pytest.approx(result["estimator_rot_err_median_rad"], abs=1e-5)
    assert np.all((table["goal_angle_rad"] >= 0.0) & (table["goal_angle_rad"] <= np.pi))
    in_band = table["goal_angle_rad"] < 0.8
    assert result["by_goal_angle"][0]["trials"] == in_band.sum()
    assert sum(row["trials"] for row in result["success_at_tau_by_goal_angle"]) == 2
    # Each trial has its own env copy, so a trial runs as in the first-entry run until it
    # would have ended there: in the region after the 10 s implies it got there before.
    assert result["success_at_tau_rate"] <= result["success_rate"]
    assert result["hold_still_success_at_tau_rate"] <= result["hold_still_success_rate"]
    assert 0.0 <= result["success_at_tau_drop_rate"] <= 1.0
    # A goal kept at tau was first reached within its 10 s (null when none was kept).
    time_to_goal = result["success_at_tau_time_to_goal_s"]
    assert time_to_goal is None or 0.0 < time_to_goal <= 10.0
    assert {
        "success_rate",
        "drop_rate",
        "time_to_goal_s",
        "hold_still_success_rate",
        "hold_still_drop_rate",
        "estimator_rot_err_median_rad",
        "estimator_rot_err_median_rad_held",
    } <= set(result)
    # The cuboid's turns by pi about its axes are symmetries: modulo them no error is larger.
    modulo = result["estimator_rot_err_modulo_symmetry_median_rad"]
    assert 0.0 <= modulo <= result["estimator_rot_err_median_rad"] + 1e-6


def test_rates_by_goal_angle_count_each_trial_in_its_bin():
    from drake_dex.learning.evaluation import by_goal_angle

    angles = np.array([0.1, 0.5, 1.0, 2.0, 3.0, np.pi])
    outcomes = {
        "success": np.array([True, False, True, False, False, False]),
        "drop": np.array([False, False, False, True, False, True]),
    }
    rows = by_goal_angle(outcomes, angles)
    assert [row["trials"] for row in rows] == [2, 1, 1, 2]  # pi falls in the last bin
    assert [row["success_rate"] for row in rows] == [0.5, 1.0, 0.0, 0.0]
    assert [row["drop_rate"] for row in rows] == [0.0, 0.0, 1.0, 0.5]
    assert rows[0]["success_rate_ci95"] == pytest.approx(wilson_interval(1, 2))
    assert rows[3]["goal_angle_rad"] == [2.4, pytest.approx(np.pi)]


def test_trials_with_goal_angles_lie_in_the_band_from_their_grasp():
    from drake_dex.assets import models_dir

    grasps = load_grasps(models_dir() / "grasps" / "cuboid.npz", stable_only=True)
    trials = draw_trials(grasps, 300, np.random.default_rng(0), goal_angles=(0.4, 0.8))
    angles = np.array(
        [
            rotation_distance(grasps[g].X_OH.inverse().rotation().matrix(), R_HG)
            for g, R_HG in trials
        ]
    )
    assert np.all((angles >= 0.4 - 1e-9) & (angles <= 0.8 + 1e-9))
    # Uniform in the band: the angle's density grows like 1 - cos(theta), so most lie high.
    assert 0.55 < np.mean(angles > 0.6) < 0.75
    uniform = draw_trials(grasps, 300, np.random.default_rng(0))
    far = [rotation_distance(grasps[g].X_OH.inverse().rotation().matrix(), R) for g, R in uniform]
    assert np.mean(np.array(far) > 0.8) > 0.8  # uniform SO(3): 0.8 rad or more 97 % of the time
    with pytest.raises(ValueError, match="goal_angles"):
        draw_trials(grasps, 3, np.random.default_rng(0), goal_angles=(0.8, 0.4))
    far = draw_trials(grasps, 50, np.random.default_rng(0), goal_angles=(2.4, 3.1416))  # pi up
    angles = [rotation_distance(grasps[g].X_OH.inverse().rotation().matrix(), R) for g, R in far]
    assert min(angles) >= 2.4 - 1e-9 and max(angles) <= np.pi + 1e-9
    with pytest.raises(ValueError, match=r"max <= pi \(3.1416 passes\)"):
        draw_trials(grasps, 3, np.random.default_rng(0), goal_angles=(2.4, 3.15))


def test_unknown_agent_lists_the_known_ones():
    assert main(["inhand", "eval", "--agent", "nonexistent", "--trials", "1"]) == 2


def test_wilson_and_pearson_intervals():
    # Wilson interval for 0 of 10: [0, 0.2775] (z = 1.96).
    lo, hi = wilson_interval(0, 10)
    assert lo == pytest.approx(0.0, abs=1e-12) and hi == pytest.approx(0.2775, abs=1e-3)
    x = np.arange(20.0)
    r, (lo, hi) = pearson_with_ci(x, 2 * x + 1)
    assert r == pytest.approx(1.0) and lo > 0.99


def test_mean_interval_is_the_normal_one_for_many_values_and_stays_in_range_for_few():
    values = np.random.default_rng(0).normal(2.0, 1.0, 2000)
    lo, hi = mean_interval(values)
    half = 1.96 * values.std(ddof=1) / np.sqrt(len(values))
    assert lo == pytest.approx(values.mean() - half, abs=0.1 * half)
    assert hi == pytest.approx(values.mean() + half, abs=0.1 * half)
    # Few skewed times to goal: the normal approximation's lower bound is negative here.
    times = np.array([0.05, 0.05, 0.1, 0.05, 9.0, 0.2])
    assert times.mean() - 1.96 * times.std(ddof=1) / np.sqrt(len(times)) < 0
    lo, hi = mean_interval(times)
    assert times.min() <= lo < times.mean() < hi <= times.max()
    assert np.all(np.isnan(mean_interval(np.array([1.5]))))  # one value: no interval


def test_parallel_trials_are_identical_for_any_workers_and_backend(
    tiny_agent, tmp_path, monkeypatch
):
    from drake_dex.learning.agent import InHandAgent
    from drake_dex.learning.evaluation import TrialRunOptions, run_trials_parallel
    from drake_dex.planning.grasp import load_grasps

    agent = InHandAgent.load(tiny_agent)
    grasps = load_grasps(agent.config.env.grasp_path(), stable_only=True)
    rng = np.random.default_rng(0)
    # Every other goal is the grasp's own orientation (reached at once), the rest far away.
    scripted = [
        (int(g), grasps[g].X_HO.rotation().matrix() if k % 2 else np.eye(3))
        for k, g in enumerate(rng.integers(10, size=5))
    ]

    def run(policy: str = "agent", **options):
        options = TrialRunOptions(num_copies=2, chunk_size=2, progress=False, **options)
        return run_trials_parallel(agent, "cuboid", scripted, 3, options, policy)

    serial = run(workers=1)
    assert serial["success"].shape == (5,) and 0 < serial["success"].sum() < 5
    cache = tmp_path / "chunks"
    runs = [run(workers=2, chunk_cache=str(cache))]
    if importlib.util.find_spec("ray") is not None:
        runs.append(run(workers=2, backend="ray"))
    for outcomes in runs:
        for key in (
            "success",
            "drop",
            "time_to_goal",
            "estimator_rotation_error",
            "return_dense",
            "return_sparse",
        ):
            np.testing.assert_array_equal(outcomes[key], serial[key])
    # The cache keeps one file a chunk; a resumed run reads the kept chunks back (here one
    # marked by hand) and runs only the missing one.
    kept = sorted(cache.glob("*.npz"))
    assert len(kept) == 3
    kept[0].unlink()
    with np.load(kept[1]) as data:
        marked = {key: data[key] for key in data.files}
    marked["time_to_goal"] = np.full_like(marked["time_to_goal"], -1.0)
    np.savez(kept[1], **marked)
    resumed = run(workers=1, chunk_cache=str(cache))
    assert len(list(cache.glob("*.npz"))) == 3
    assert np.sum(resumed["time_to_goal"] == -1.0) == len(marked["time_to_goal"])
    np.testing.assert_array_equal(resumed["success"], serial["success"])
    # Other code (another source digest) reuses none of them.
    from drake_dex.learning import evaluation

    monkeypatch.setattr(evaluation, "source_digest", lambda: "other code")
    run(workers=1, chunk_cache=str(cache))
    assert len(list(cache.glob("*.npz"))) == 6
    # Holding still reaches a goal equal to the start orientation at once, and no other.
    held = run("hold-still", workers=1)
    assert held["success"].tolist() == [False, True, False, True, False]
    assert np.all(held["time_to_goal"][1::2] <= 0.05 + 1e-9)
    # The discounted sparse return of a one-goal trial: the success reward at its first step
    # (gamma^0), nothing for the others.
    weight = agent.config.env.reward.success
    np.testing.assert_allclose(held["return_sparse"], [0.0, weight, 0.0, weight, 0.0])
    # The agent's successes, whenever they came: weight x gamma^(steps before success).
    gamma, period = agent.config.ppo.gamma_sparse, agent.config.env.policy_period
    steps = np.round(serial["time_to_goal"] / period) - 1
    expected = np.where(serial["success"], weight * gamma ** np.nan_to_num(steps), 0.0)
    np.testing.assert_allclose(serial["return_sparse"], expected, rtol=1e-12)
