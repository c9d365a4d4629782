"""The paired comparison of two trial CSVs: discordant counts, the sign test, the bins."""

import csv

import pytest

from drake_dex.cli import main
from drake_dex.learning.paired import paired_comparison


def write_trials(path, successes, drops, goal_angles, columns="agent"):
    with path.open("w", newline="") as file:
        writer = csv.writer(file)
        writer.writerow(
            ["trial", "grasp", "goal_angle_rad", f"{columns}_success", f"{columns}_drop"]
        )
        for t, (s, d, angle) in enumerate(zip(successes, drops, goal_angles, strict=True)):
            writer.writerow([t, t % 3, angle, s, d])
    return path


ANGLES = [0.5, 0.5, 1.0, 1.0, 1.0, 2.0, 2.0, 3.0, 3.0, 3.0]


def test_discordant_trials_and_the_sign_test_have_their_closed_form_values(tmp_path):
    # New succeeds on trials 0-5, parent on trials 0 and 9: 5 discordant for new, 1 for the
    # parent; the two-sided sign test gives 2 (6 + 1) / 2^6 = 0.21875.
    new = write_trials(tmp_path / "new.csv", [1] * 6 + [0] * 4, [0] * 9 + [1], ANGLES)
    parent = write_trials(tmp_path / "parent.csv", [1] + [0] * 8 + [1], [0] * 10, ANGLES)
    result = paired_comparison([(new, parent)])
    assert result["trials"] == 10
    assert result["success"] == {
        "only_new": 5, "only_parent": 1, "p_value": pytest.approx(0.21875), "new": 6, "parent": 2,
    }  # fmt: skip
    assert result["drop"]["only_new"] == 1 and result["drop"]["p_value"] == pytest.approx(1.0)
    bins = [
        (r["trials"], r["new_successes"], r["parent_successes"]) for r in result["by_goal_angle"]
    ]
    assert bins == [(2, 2, 1), (3, 3, 0), (2, 1, 0), (3, 0, 1)]
    same = paired_comparison([(new, new)])
    assert same["success"]["only_new"] == 0 and same["success"]["p_value"] == 1.0


def test_pairs_from_several_seeds_pool_their_trials(tmp_path):
    # Seed A: new alone succeeds on 3 trials; seed B: on 2, the parent alone on 1. Pooled:
    # 5 against 1 discordant, the same p = 0.21875 as one file pair with those counts.
    angles = [0.5, 1.0, 2.0, 3.0]
    new_a = write_trials(tmp_path / "new_a.csv", [1, 1, 1, 0], [0] * 4, angles)
    parent_a = write_trials(tmp_path / "parent_a.csv", [0] * 4, [0, 0, 0, 1], angles)
    new_b = write_trials(tmp_path / "new_b.csv", [0, 1, 1, 0], [0] * 4, angles[:2] * 2)
    parent_b = write_trials(tmp_path / "parent_b.csv", [1, 0, 0, 0], [0] * 4, angles[:2] * 2)
    result = paired_comparison([(new_a, parent_a), (new_b, parent_b)])
    assert result["trials"] == 8 and len(result["pairs"]) == 2
    assert result["success"] == {
        "only_new": 5, "only_parent": 1, "p_value": pytest.approx(0.21875), "new": 5, "parent": 1,
    }  # fmt: skip
    assert result["drop"] == {
        "only_new": 0, "only_parent": 1, "p_value": pytest.approx(1.0), "new": 0, "parent": 1,
    }  # fmt: skip
    bins = [
        (r["trials"], r["new_successes"], r["parent_successes"]) for r in result["by_goal_angle"]
    ]
    assert bins == [(3, 2, 1), (3, 2, 0), (1, 1, 0), (1, 0, 0)]
    with pytest.raises(ValueError, match=r"at least one \(new, parent\) pair"):
        paired_comparison([])


def test_the_command_writes_json_and_bad_files_are_named(tmp_path, capsys):
    new = write_trials(tmp_path / "new.csv", [1, 0], [0, 0], [0.5, 1.0], columns="sampled")
    parent = write_trials(tmp_path / "parent.csv", [0, 0], [0, 1], [0.5, 1.0], columns="sampled")
    out = tmp_path / "paired.json"
    argv = ["inhand", "paired", "--trials-csvs", str(new), str(parent), "--columns", "sampled"]
    assert main([*argv, "--json", str(out)]) == 0
    assert "success: only new 1, only parent 0" in capsys.readouterr().out
    assert out.is_file()
    twice = [*argv, "--trials-csvs", str(new), str(parent)]
    assert main(twice) == 0
    assert "success: only new 2, only parent 0" in capsys.readouterr().out
    with pytest.raises(ValueError, match=r"has no column 'agent_success'"):
        paired_comparison([(new, parent)])
    shorter = write_trials(tmp_path / "short.csv", [1], [0], [0.5], columns="sampled")
    with pytest.raises(ValueError, match=r"hold different trials"):
        paired_comparison([(new, shorter)], columns="sampled")
    # A run of the parent's first trial only pairs with it when asked, on that trial alone.
    subset = paired_comparison([(shorter, parent)], columns="sampled", allow_subset=True)
    assert subset["trials"] == 1 and subset["success"]["only_new"] == 1
    with pytest.raises(ValueError, match=r"hold different trials"):  # not the other way round
        paired_comparison([(new, shorter)], columns="sampled", allow_subset=True)
    subset_argv = ["inhand", "paired", "--trials-csvs", str(shorter), str(parent), "--subset"]
    assert main([*subset_argv, "--columns", "sampled"]) == 0
    assert "success: only new 1, only parent 0" in capsys.readouterr().out
    other = write_trials(tmp_path / "other.csv", [1, 0], [0, 0], [0.5, 2.0], columns="sampled")
    with pytest.raises(ValueError, match=r"trial 1: goal_angle_rad 1.0 .* but 2.0"):
        paired_comparison([(new, other)], columns="sampled")
    with pytest.raises(FileNotFoundError, match=r"missing.csv not found"):
        paired_comparison([(tmp_path / "missing.csv", parent)])
