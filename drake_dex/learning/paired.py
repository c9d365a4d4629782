"""Paired comparison of two policies on the same trials, from two `--trials-csv` files.

On shared trials, what decides between two policies is the trials only one of them succeeded
on (or dropped): McNemar's exact test, the two-sided sign test on those discordant trials.
Unpaired 95 % intervals over 400 trials overlap for differences that this test resolves.
Pairs from several seeds pool their trials (repeat `--trials-csvs`).

    drake-dex inhand paired --trials-csvs NEW.csv PARENT.csv [--trials-csvs NEW2 PARENT2]
        [--columns agent] --json PATH
"""

import csv
import itertools
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from scipy.stats import binomtest

from drake_dex.learning.evaluation import GOAL_ANGLE_BINS, goal_angle_bins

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


def _same_trials(
    new_path: Path, parent_path: Path, allow_subset: bool = False
) -> tuple[dict, dict, list[int]]:
    """Both files' rows and the trials compared, checked to be the same (grasp and goal
    angle): all of them, or with `allow_subset` the new file's, which the parent must hold."""
    new, parent = read_trials_csv(new_path), read_trials_csv(parent_path)
    if not (new.keys() <= parent.keys() if allow_subset else new.keys() == parent.keys()):
        raise ValueError(
            f"{new_path} ({len(new)} trials) and {parent_path} ({len(parent)}) hold different "
            "trials: make both with the same --trials and --seed"
            + ("" if allow_subset else " (or the new with --first-trials, paired with --subset)")
        )
    trials = sorted(new)
    for t in trials:
        for key in ("grasp", "goal_angle_rad"):
            if abs(float(new[t][key]) - float(parent[t][key])) > 1e-5:
                raise ValueError(
                    f"trial {t}: {key} {new[t][key]} in {new_path} but {parent[t][key]} in "
                    f"{parent_path}: not the same trials"
                )
    return new, parent, trials


def paired_comparison(
    pairs: Sequence[tuple[Path, Path]], columns: str = "agent", allow_subset: bool = False
) -> dict:
    """Compares the `{columns}_success` and `{columns}_drop` outcomes of pairs of trial CSVs
    (new, parent), each pair made on the same trials (same grasp and goal angle per trial,
    else an error; with `allow_subset` the new file may hold only some of the parent's trials,
    and those are compared); several pairs (other seeds) pool their trials into one test.

    Returns, per outcome, `only_new`, `only_parent` (the discordant trials), `p_value` (the
    two-sided sign test on them; 1 without any), `new` and `parent` (totals); `trials`;
    `pairs` (the files); and `by_goal_angle`: each bin's trials and both policies'
    successes there.
    """
    if not pairs:
        raise ValueError("paired_comparison needs at least one (new, parent) pair of CSVs")
    pooled: dict[str, list[np.ndarray]] = {
        key: []
        for key in [
            "goal_angle_rad",
            *(f"{who}_{o}" for who in ("new", "parent") for o in OUTCOMES),
        ]
    }
    for new_path, parent_path in pairs:
        new, parent, trials = _same_trials(Path(new_path), Path(parent_path), allow_subset)
        pooled["goal_angle_rad"].append(np.array([float(new[t]["goal_angle_rad"]) for t in trials]))
        for outcome in OUTCOMES:
            column = f"{columns}_{outcome}"
            pooled[f"new_{outcome}"].append(_outcome(new, trials, column, new_path))
            pooled[f"parent_{outcome}"].append(_outcome(parent, trials, column, parent_path))
    joined = {key: np.concatenate(values) for key, values in pooled.items()}
    result: dict = {
        "trials": len(joined["goal_angle_rad"]),
        "columns": columns,
        "pairs": [[str(new_path), str(parent_path)] for new_path, parent_path in pairs],
    }
    for outcome in OUTCOMES:
        a, b = joined[f"new_{outcome}"], joined[f"parent_{outcome}"]
        only_new, only_parent = int((a & ~b).sum()), int((b & ~a).sum())
        discordant = only_new + only_parent
        result[outcome] = {
            "only_new": only_new,
            "only_parent": only_parent,
            "p_value": binomtest(only_new, discordant).pvalue if discordant else 1.0,
            "new": int(a.sum()),
            "parent": int(b.sum()),
        }
    bins = goal_angle_bins(joined["goal_angle_rad"])
    result["by_goal_angle"] = [
        {
            "goal_angle_rad": [float(low), float(high)],
            "trials": int((bins == i).sum()),
            "new_successes": int(joined["new_success"][bins == i].sum()),
            "parent_successes": int(joined["parent_success"][bins == i].sum()),
        }
        for i, (low, high) in enumerate(itertools.pairwise(GOAL_ANGLE_BINS))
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
