"""Paired comparison of two `inhand eval --trials-csv` files made on the same trials.

    python docs/results/cuboid_dagger_follow/paired.py NEW.csv PARENT.csv

Prints, for success and drops, the trials only each agent had (with the two-sided sign test
on those discordant trials) and the successes in `inhand eval`'s goal-angle bins.
"""

import csv
import sys

import numpy as np
from scipy.stats import binomtest

from drake_dex.learning.evaluation import by_goal_angle


def load(path: str) -> dict[int, dict[str, str]]:
    with open(path, newline="") as f:
        return {int(row["trial"]): row for row in csv.DictReader(f)}


def main(new_path: str, parent_path: str) -> None:
    new, parent = load(new_path), load(parent_path)
    if new.keys() != parent.keys():
        raise SystemExit(f"{new_path} and {parent_path} hold different trials")
    for column in ("agent_success", "agent_drop"):
        only_new = sum(int(new[t][column]) and not int(parent[t][column]) for t in new)
        only_parent = sum(int(parent[t][column]) and not int(new[t][column]) for t in new)
        discordant = only_new + only_parent
        p = binomtest(only_new, discordant).pvalue if discordant else 1.0
        print(
            f"{column}: only new {only_new}, only parent {only_parent}, sign test p = {p:.2g}; "
            f"totals {sum(int(new[t][column]) for t in new)} / "
            f"{sum(int(parent[t][column]) for t in parent)} of {len(new)}"
        )
    trials = sorted(new)
    goal_angles = np.array([float(new[t]["goal_angle_rad"]) for t in trials])
    successes = {
        name: np.array([int(rows[t]["agent_success"]) for t in trials])
        for name, rows in (("new", new), ("parent", parent))
    }
    for row in by_goal_angle(successes, goal_angles):
        low, high = row["goal_angle_rad"]
        goals = row["trials"]
        counts = [round(row[f"{name}_rate"] * goals) if goals else 0 for name in successes]
        print(
            f"goal angle {low:.1f}-{high:.2f} rad: {goals} goals, "
            f"successes {counts[0]} / {counts[1]}"
        )


if __name__ == "__main__":
    main(*sys.argv[1:3])
