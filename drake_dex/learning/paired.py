"""Paired comparison of two policies on the same trials, from two `--trials-csv` files.

On shared trials, what decides between two policies is the trials only one of them succeeded
on (or dropped): McNemar's exact test, the two-sided sign test on those discordant trials.
Unpaired 95 % intervals over 400 trials overlap for differences that this test resolves.

    drake-dex inhand paired --trials-csvs NEW.csv PARENT.csv [--columns agent] --json PATH
"""

import csv
from pathlib import Path

import numpy as np
from scipy.stats import binomtest

from drake_dex.learning.evaluation import by_goal_angle

OUTCOMES = ("success", "drop")


def read_trials_csv(path: Path) -> dict[int, dict[str, str]]:
    """The rows of an `inhand eval` (or `inhand reach`) `--trials-csv` file, by trial."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"trials CSV {path} not found")
    with path.open(newline="") as file:
        rows = list(csv.DictReader(file))
    if not rows or "trial" not in rows[0]:
        raise ValueError(f"{path} holds no trial rows (a --trials-csv file has a 'trial' column)")
    return {int(row["trial"]): row for row in rows}


def _outcome(rows: dict[int, dict[str, str]], trials: list[int], column: str, path: Path):
    if column not in rows[trials[0]]:
        raise ValueError(f"{path} has no column {column!r}; its columns: {list(rows[trials[0]])}")
    return np.array([int(rows[t][column]) for t in trials], bool)


def paired_comparison(new_path: Path, parent_path: Path, columns: str = "agent") -> dict:
    """Compares the `{columns}_success` and `{columns}_drop` outcomes of two trial CSVs made
    on the same trials (same grasp and goal angle per trial, else an error).

    Returns, per outcome, `only_new`, `only_parent` (the discordant trials), `p_value` (the
    two-sided sign test on them; 1 without any), `new` and `parent` (totals); `trials`; and
    `by_goal_angle`: each bin's trials and both policies' successes there.
    """
    new, parent = read_trials_csv(new_path), read_trials_csv(parent_path)
    if new.keys() != parent.keys():
        raise ValueError(
            f"{new_path} ({len(new)} trials) and {parent_path} ({len(parent)}) hold different "
            "trials: make both with the same --trials and --seed"
        )
    trials = sorted(new)
    for t in trials:
        for key in ("grasp", "goal_angle_rad"):
            if abs(float(new[t][key]) - float(parent[t][key])) > 1e-5:
                raise ValueError(
                    f"trial {t}: {key} {new[t][key]} in {new_path} but {parent[t][key]} in "
                    f"{parent_path}: not the same trials"
                )
    result: dict = {"trials": len(trials), "columns": columns}
    outcomes = {}
    for outcome in OUTCOMES:
        column = f"{columns}_{outcome}"
        a = _outcome(new, trials, column, new_path)
        b = _outcome(parent, trials, column, parent_path)
        only_new, only_parent = int((a & ~b).sum()), int((b & ~a).sum())
        discordant = only_new + only_parent
        result[outcome] = {
            "only_new": only_new,
            "only_parent": only_parent,
            "p_value": binomtest(only_new, discordant).pvalue if discordant else 1.0,
            "new": int(a.sum()),
            "parent": int(b.sum()),
        }
        outcomes[outcome] = (a, b)
    goal_angles = np.array([float(new[t]["goal_angle_rad"]) for t in trials])
    a, b = outcomes["success"]
    bins = by_goal_angle({"new": a, "parent": b}, goal_angles)
    result["by_goal_angle"] = [
        {
            "goal_angle_rad": row["goal_angle_rad"],
            "trials": row["trials"],
            "new_successes": round(row["new_rate"] * row["trials"]) if row["trials"] else 0,
            "parent_successes": round(row["parent_rate"] * row["trials"]) if row["trials"] else 0,
        }
        for row in bins
    ]
    return result


def format_paired(result: dict) -> str:
    """The comparison as lines for a terminal."""
    lines = []
    for outcome in OUTCOMES:
        r = result[outcome]
        lines.append(
            f"{outcome}: only new {r['only_new']}, only parent {r['only_parent']}, sign test "
            f"p = {r['p_value']:.2g}; totals {r['new']} / {r['parent']} of {result['trials']}"
        )
    for row in result["by_goal_angle"]:
        low, high = row["goal_angle_rad"]
        lines.append(
            f"goal angle {low:.1f}-{high:.2f} rad: {row['trials']} goals, successes "
            f"{row['new_successes']} / {row['parent_successes']}"
        )
    return "\n".join(lines)
