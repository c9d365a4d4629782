"""Which way can each grasp turn the cuboid? For each of the 128 seed-0 uniform trials of
`sample_terminal8_uniform_seed0_128_trials.csv` (the 0.4 s sampling planner), it puts a copy
of the trial's grasp (its randomised physics drawn here, not the run's) into 32 model copies,
holds 31 random joint-target velocities there for 0.4 s (each joint N(0, 0.5^2) action units
a step; one copy holds still) and takes the object's rotation vectors in H of the rollouts
that keep it. Their principal axis (the first right singular vector) is the grasp's easy axis;
its |cos| with the goal's geodesic axis is the trial's alignment. Writes axis_probe.csv,
axis_probe.json (success by alignment) and axis_probe.png here.

    python docs/results/in_grasp_reach/axis_probe.py   (3 minutes)
"""

import csv
from dataclasses import replace
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402
from scipy.stats import fisher_exact  # noqa: E402
from tqdm import tqdm  # noqa: E402

from drake_dex.io import write_json, write_png, write_text  # noqa: E402
from drake_dex.learning.agent import InHandAgent  # noqa: E402
from drake_dex.learning.evaluation import (  # noqa: E402
    evaluation_env_config,
    evaluation_trials,
    wilson_interval,
)
from drake_dex.learning.inhand_env import NUM_JOINTS, InHandEnv  # noqa: E402

HERE = Path(__file__).parent
RUN = HERE / "sample_terminal8_uniform_seed0_128_trials.csv"
SAMPLES, STEPS, MAGNITUDE = 32, 8, 0.5
BINS = [0.0, 1 / 3, 2 / 3, 1.0]


def probe(model: InHandEnv, state, rng: np.random.Generator) -> np.ndarray:
    """(m, 3) the object's rotation vectors in H after random held joint-target velocities
    from `state`, over the m rollouts that keep it."""
    for j in range(SAMPLES):
        model.set_copy_state(j, state)
    actions = MAGNITUDE * rng.standard_normal((SAMPLES, NUM_JOINTS))
    actions[0] = 0.0
    q_desired = np.tile(state.q_desired, (SAMPLES, 1))
    for _ in range(STEPS):
        X_HO = model.simulate(
            q_desired + model.config.action_scale * actions, model.config.policy_period
        )
        q_desired = model.joint_targets()
    offset = np.linalg.norm(X_HO[:, :3, 3] - state.X_HO[:3, 3], axis=1)
    held = offset < model.config.drop_distance
    return Rotation.from_matrix(X_HO[held, :3, :3] @ state.X_HO[:3, :3].T).as_rotvec()


def _rate(success: np.ndarray, drop: np.ndarray) -> dict:
    """Trials, successes, the success rate with its 95 % Wilson interval, and drops."""
    n, k = len(success), int(success.sum())
    return {
        "trials": n,
        "successes": k,
        "success_rate": k / n if n else None,
        "ci95": wilson_interval(k, n) if n else None,
        "drops": int(drop.sum()),
    }


if __name__ == "__main__":
    with RUN.open() as f:
        run = list(csv.DictReader(f))
    agent = InHandAgent.load("cuboid_dagger_tau_uniform")
    _, scripted = evaluation_trials(agent, agent.object_name, len(run), seed=0)
    env = InHandEnv(evaluation_env_config(agent, 8, seed=0))
    model = InHandEnv(replace(env.config, num_copies=SAMPLES, max_goals=1))
    model.reset(seed=0)
    rng = np.random.default_rng(0)
    rows = []
    for start in tqdm(range(0, len(scripted), env.num_envs), desc="trials"):
        env.set_trials(scripted[start : start + env.num_envs])
        env.reset(seed=start)
        X_HO, R_HG, _ = env.privileged_state()
        for k in range(env.num_envs):
            t = start + k
            state = env.copy_state(k)
            omega = probe(model, state, rng)
            goal = Rotation.from_matrix(R_HG[k] @ X_HO[k, :3, :3].T).as_rotvec()
            axis = goal / np.linalg.norm(goal)
            _, singular, Vt = np.linalg.svd(omega, full_matrices=False)
            rows.append(
                {
                    "trial": t,
                    "goal_angle_rad": float(run[t]["goal_angle_rad"]),
                    "alignment": float(abs(Vt[0] @ axis)),
                    "anisotropy": float(singular[0] / singular[1]),
                    "best_turn_toward_goal_rad": float(np.max(omega @ axis)),
                    "sampled_success": int(run[t]["sampled_success"]),
                    "sampled_drop": int(run[t]["sampled_drop"]),
                }
            )
    env.close()
    model.close()
    names = list(rows[0])
    lines = [",".join(names)] + [",".join(f"{row[n]:.6g}" for n in names) for row in rows]
    write_text(HERE / "axis_probe.csv", "\n".join(lines) + "\n")
    alignment = np.array([row["alignment"] for row in rows])
    success = np.array([row["sampled_success"] for row in rows], bool)
    drop = np.array([row["sampled_drop"] for row in rows], bool)
    angle = np.array([row["goal_angle_rad"] for row in rows])
    far = angle > 0.8
    summary = {"trials": len(rows), "goals_beyond_0.8_rad": int(far.sum()), "bins": []}
    for low, high in zip(BINS[:-1], BINS[1:], strict=True):
        summary["bins"].append(
            {
                "alignment": [low, high],
                **_rate(
                    *(o[far & (alignment >= low) & (alignment <= high)] for o in (success, drop))
                ),
            }
        )
    top, bottom = far & (alignment > BINS[2]), far & (alignment < BINS[1])
    table = [[int(success[m].sum()), int((~success[m]).sum())] for m in (top, bottom)]
    summary["fisher_p_top_against_bottom_third"] = float(fisher_exact(table).pvalue)
    summary["pearson_alignment_success"] = float(np.corrcoef(alignment[far], success[far])[0, 1])
    summary["by_goal_angle"] = [
        {
            "goal_angle_rad": [low, high],
            "aligned_above_0.5": _rate(
                *(o[(angle >= low) & (angle < high) & (alignment > 0.5)] for o in (success, drop))
            ),
            "aligned_below_0.5": _rate(
                *(o[(angle >= low) & (angle < high) & (alignment <= 0.5)] for o in (success, drop))
            ),
        }
        for low, high in [(0.8, 1.6), (1.6, 2.4), (2.4, np.pi + 1e-9)]
    ]
    write_json(HERE / "axis_probe.json", summary)
    fig, ax = plt.subplots(figsize=(6, 4))
    centers = [(b["alignment"][0] + b["alignment"][1]) / 2 for b in summary["bins"]]
    rates = [b["success_rate"] for b in summary["bins"]]
    errors = np.array(
        [[r - b["ci95"][0], b["ci95"][1] - r] for r, b in zip(rates, summary["bins"], strict=True)]
    ).T
    ax.errorbar(centers, rates, yerr=errors, fmt="o", capsize=4)
    ax.set_xlabel("|cos| of the goal axis with the grasp's easy axis")
    ax.set_ylabel("sampling planner success (goals > 0.8 rad)")
    ax.set_ylim(0, 1)
    ax.grid(alpha=0.3)
    write_png(HERE / "axis_probe.png", fig, dpi=90)
    print(summary)
