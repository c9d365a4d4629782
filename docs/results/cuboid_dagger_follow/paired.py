"""Paired comparison of two `inhand eval --trials-csv` files made on the same trials.

    python docs/results/cuboid_dagger_follow/paired.py NEW.csv PARENT.csv

Prints, for success and drops, the trials only each agent had (with the two-sided sign test
on those discordant trials) and the successes by goal angle band.
"""

import csv
import sys

from scipy.stats import binomtest

BANDS = ((0.0, 0.8), (0.8, 1.6), (1.6, 2.4), (2.4, 4.0))  # [rad]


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
    for low, high in BANDS:
        trials = [t for t in new if low <= float(new[t]["goal_angle_rad"]) < high]
        print(
            f"goal angle {low}-{high} rad: {len(trials)} goals, successes "
            f"{sum(int(new[t]['agent_success']) for t in trials)} / "
            f"{sum(int(parent[t]['agent_success']) for t in trials)}"
        )


if __name__ == "__main__":
    main(*sys.argv[1:3])
