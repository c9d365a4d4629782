"""The paper's simulation experiments (section IV-A): grasp-selection strategies and the
correlation of the critic score with success.

A trial: the object rests on the table in one of its stable poses with a random yaw, the
goal R_WG is uniform on SO(3). The candidates are the object's stable grasps whose hand
points down (within `max_tilt`) at that object pose. A strategy picks one candidate (and,
with move base, a final base yaw psi); the in-hand episode then starts from that grasp,
hand palm-down, with the goal in the hand frame R_HG = (Rz(psi) R_WO R_OH)^T R_WG.

A trial succeeds when the object first comes within 0.4 rad of the goal (the issue's
environment), or, with `success_at_tau`, when it is within 0.4 rad after the goal's 10 s
(the paper's protocol); results record which under "protocol".
"""

from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import trimesh  # noqa: E402
from pydrake.math import RigidTransform, RotationMatrix  # noqa: E402

from drake_dex.geometry import rotations_at_angles, uniform_rotations  # noqa: E402
from drake_dex.io import write_json, write_png, write_text  # noqa: E402
from drake_dex.learning.agent import InHandAgent  # noqa: E402
from drake_dex.learning.evaluation import (  # noqa: E402
    DEFAULT_TRIAL_OPTIONS,
    TrialRunOptions,
    mean_interval,
    run_trials_parallel,
    wilson_interval,
)
from drake_dex.objects import get_object  # noqa: E402
from drake_dex.observation import ShapeEncoder  # noqa: E402
from drake_dex.planning.grasp import Grasp, load_grasps  # noqa: E402
from drake_dex.scoring.critic_scoring import default_yaws, goal_in_hand, hand_poses, score_grasps  # noqa: E402

STRATEGIES = (
    "all",
    "most_robust",
    "highest_scoring",
    "highest_scoring_move_base",
    "lowest_scoring",
)
PAPER_ORDER = (
    ("highest_scoring", "most_robust"),
    ("most_robust", "all"),
    ("all", "lowest_scoring"),
    ("highest_scoring_move_base", "highest_scoring"),
)
"""The paper's claims, each (better, worse): HS > MR > All > LS and move base > HS."""


@dataclass
class TrialSetup:
    X_WO: RigidTransform
    R_WG: RotationMatrix
    candidates: list[int]  # indices into the grasp list


def sample_trials(
    grasps: list[Grasp],
    object_name: str,
    num: int,
    rng: np.random.Generator,
    max_tilt: float = 0.35,
) -> list[TrialSetup]:
    """Object resting poses (with yaw) and uniform goals that leave at least one candidate."""
    mesh = get_object(object_name).mesh()
    poses, probabilities = trimesh.poses.compute_stable_poses(mesh, n_samples=200, threshold=0.01)
    if len(poses) == 0:  # rests in any orientation (a sphere)
        poses = [np.pad(R, ((0, 1), (0, 1))) for R in uniform_rotations(rng, 64)]
        probabilities = np.ones(64)
    probabilities = np.asarray(probabilities) / np.sum(probabilities)
    X_OH = np.stack([g.X_OH.GetAsMatrix4() for g in grasps])
    trials = []
    while len(trials) < num:
        R_rest = np.asarray(poses[rng.choice(len(poses), p=probabilities)])[:3, :3]
        R_WO = RotationMatrix.MakeZRotation(rng.uniform(-np.pi, np.pi)).matrix() @ R_rest
        z_W = np.einsum("ij,njk->nik", R_WO, X_OH[:, :3, :3])[:, :, 2]  # hand z axes in W
        tilt = np.arccos(np.clip(-z_W[:, 2], -1.0, 1.0))  # 0 when pointing straight down
        candidates = np.flatnonzero(tilt < max_tilt).tolist()
        if candidates:
            R_WG = RotationMatrix(uniform_rotations(rng, 1)[0])
            trials.append(
                TrialSetup(RigidTransform(RotationMatrix(R_WO), [0, 0, 0.1]), R_WG, candidates)
            )
    return trials


def choose(
    strategy: str,
    agent: InHandAgent,
    encoder: ShapeEncoder,
    grasps: list[Grasp],
    trial: TrialSetup,
    yaws: np.ndarray,
    rng: np.random.Generator,
) -> tuple[int, float, float]:
    """(grasp index, final yaw, v_s(0) of the choice) for one trial."""
    candidates = [grasps[i] for i in trial.candidates]
    if strategy == "highest_scoring_move_base":
        table = score_grasps(agent.critic, encoder, candidates, trial.X_WO, trial.R_WG, yaws)
        return trial.candidates[table.best_grasp], float(yaws[table.best_yaw]), table.best_value
    table = score_grasps(agent.critic, encoder, candidates, trial.X_WO, trial.R_WG, np.zeros(1))
    if strategy == "all":
        k = int(rng.integers(len(candidates)))
    elif strategy == "most_robust":
        k = int(np.argmax([g.quality for g in candidates]))
    elif strategy == "highest_scoring":
        k = table.best_grasp
    elif strategy == "lowest_scoring":
        k = int(np.argmin(table.values[:, 0]))
    else:
        raise ValueError(f"strategy {strategy!r} unknown; known: {', '.join(STRATEGIES)}")
    return trial.candidates[k], 0.0, float(table.values[k, 0])


def _stats(outcomes: dict[str, np.ndarray]) -> dict:
    n = len(outcomes["success"])
    reached = outcomes["time_to_goal"][outcomes["success"]]
    return {
        "success_rate": float(outcomes["success"].mean()),
        "drop_rate": float(outcomes["drop"].mean()),
        "time_to_goal_s": float(np.mean(reached)) if len(reached) else float("nan"),
        "ci95": {
            "success_rate": wilson_interval(int(outcomes["success"].sum()), n),
            "drop_rate": wilson_interval(int(outcomes["drop"].sum()), n),
            "time_to_goal_s": mean_interval(reached),
        },
        "trials": n,
    }


def strategies_experiment(
    agent_name: str,
    objects: list[str],
    trials: int,
    seed: int,
    out_dir: Path,
    options: TrialRunOptions = DEFAULT_TRIAL_OPTIONS,
    success_at_tau: bool = False,
    stop_angle: float = 0.0,
) -> dict:
    """Runs every strategy on the same trials per object; writes Markdown, CSV, PNG, JSON.

    The trials of all strategies of an object run together in parallel (`run_trials_parallel`).
    `success_at_tau`: judge each trial after its 10 s (the paper's protocol). `stop_angle`
    [rad]: the agent stops while its estimate is this near the goal (0: never).
    """
    agent = InHandAgent.load(agent_name)
    for name in objects:
        if name != agent.object_name and agent.object_name != "shapes":
            raise ValueError(
                f"agent {agent.name!r} is trained for {agent.object_name!r}, not {name!r}"
            )
    rng = np.random.default_rng(seed)
    yaws = default_yaws(90)
    per_object: dict[str, dict] = {}
    pooled: dict[str, dict[str, list]] = {
        s: {"success": [], "drop": [], "time_to_goal": []} for s in STRATEGIES
    }
    trial_rows = ["object,trial,strategy,grasp,yaw,success,drop,time_to_goal_s"]
    for name in objects:
        grasps = load_grasps(agent.grasp_file(name), stable_only=True)
        encoder = ShapeEncoder(get_object(name))
        setups = sample_trials(grasps, name, trials, rng)
        scripted, chosen = [], []
        for strategy in STRATEGIES:
            for trial in setups:
                g, yaw, _ = choose(strategy, agent, encoder, grasps, trial, yaws, rng)
                _, X_WH_final = hand_poses(grasps[g], trial.X_WO, yaw)
                # In-hand phase palm-down: the goal seen from the final hand frame.
                scripted.append((g, goal_in_hand(X_WH_final, trial.R_WG).matrix()))
                chosen.append((strategy, g, yaw))
        outcomes = run_trials_parallel(
            agent,
            name,
            scripted,
            seed,
            options,
            success_at_timeout=success_at_tau,
            stop_angle=stop_angle,
        )
        per_object[name] = {}
        for k, strategy in enumerate(STRATEGIES):
            part = {key: value[k * trials : (k + 1) * trials] for key, value in outcomes.items()}
            per_object[name][strategy] = _stats(part)
            for key in pooled[strategy]:
                pooled[strategy][key].extend(part[key].tolist())
        for k, (strategy, g, yaw) in enumerate(chosen):
            trial_rows.append(
                f"{name},{k % trials},{strategy},{g},{yaw:.6f},{int(outcomes['success'][k])},"
                f"{int(outcomes['drop'][k])},{outcomes['time_to_goal'][k]:.3f}"
            )
    aggregate = {s: _stats({k: np.array(v) for k, v in pooled[s].items()}) for s in STRATEGIES}
    base = aggregate["all"]["success_rate"]
    for s in STRATEGIES:
        aggregate[s]["improvement_vs_all_pts"] = 100.0 * (aggregate[s]["success_rate"] - base)
        aggregate[s]["improvement_vs_all_pts_ci95"] = paired_difference(pooled, s, "all")[1]
    result = {
        "agent": agent.name,
        "objects": objects,
        "seed": seed,
        "trials": trials,
        "protocol": protocol_name(success_at_tau),
        "stop_angle": stop_angle,
        "strategies": aggregate,
        "paired_differences": {
            f"{better} - {worse}": dict(
                zip(("pts", "ci95"), paired_difference(pooled, better, worse), strict=True)
            )
            for better, worse in PAPER_ORDER
        },
        "per_object": per_object,
    }
    _write_strategy_outputs(result, Path(out_dir))
    write_text(Path(out_dir) / "strategies_trials.csv", "\n".join(trial_rows) + "\n")
    return result


def protocol_name(success_at_tau: bool) -> str:
    """How a trial was judged: "at_tau" (after the 10 s) or "first_entry"."""
    return "at_tau" if success_at_tau else "first_entry"


def paired_difference(
    pooled: dict[str, dict[str, list]], better: str, worse: str
) -> tuple[float, list[float]]:
    """Success of `better` minus `worse` in points, and its 95 % interval: every strategy ran
    on the same setups (object pose, goal), so the interval is of the per-setup differences'
    mean (percentile bootstrap), tighter than comparing the two rates' own intervals."""
    difference = np.array(pooled[better]["success"], float) - np.array(
        pooled[worse]["success"], float
    )
    return 100.0 * float(difference.mean()), [100.0 * b for b in mean_interval(difference)]


def _write_strategy_outputs(result: dict, out_dir: Path) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    lines = [
        "| strategy | success vs All [pts] (paired 95 % CI) | success rate (95 % CI) "
        "| dropped [%] | time to goal [s] |",
        "|---|---|---|---|---|",
    ]
    for s, r in result["strategies"].items():
        lo, hi = r["ci95"]["success_rate"]
        d_lo, d_hi = r["improvement_vs_all_pts_ci95"]
        lines.append(
            f"| {s} | {r['improvement_vs_all_pts']:+.1f} ({d_lo:+.1f} to {d_hi:+.1f}) "
            f"| {r['success_rate']:.3f} ({lo:.3f}-{hi:.3f}) "
            f"| {100 * r['drop_rate']:.1f} | {r['time_to_goal_s']:.2f} |"
        )
    lines += [
        "",
        f"{result['trials']} trials per strategy and object; success judged "
        + ("after the goal's 10 s." if result["protocol"] == "at_tau" else "at the first entry."),
        "",
        "| the paper's claim | difference [pts] (paired 95 % CI) | holds outside the interval |",
        "|---|---|---|",
    ]
    for claim, d in result["paired_differences"].items():
        better, worse = claim.split(" - ")
        lo, hi = d["ci95"]
        lines.append(
            f"| {better} > {worse} | {d['pts']:+.1f} ({lo:+.1f} to {hi:+.1f}) "
            f"| {'yes' if lo > 0 else 'no'} |"
        )
    write_text(out_dir / "strategies.md", "\n".join(lines) + "\n")
    rows = ["object,strategy,success_rate,drop_rate,time_to_goal_s,trials"]
    for name, strategies in result["per_object"].items():
        for s, r in strategies.items():
            rows.append(
                f"{name},{s},{r['success_rate']:.4f},{r['drop_rate']:.4f},{r['time_to_goal_s']:.3f},{r['trials']}"
            )
    write_text(out_dir / "strategies.csv", "\n".join(rows) + "\n")
    write_json(out_dir / "strategies.json", result)
    fig, ax = plt.subplots(figsize=(max(6, 1.2 * len(result["per_object"])), 4))
    width = 0.8 / len(STRATEGIES)
    for k, s in enumerate(STRATEGIES):
        values = [result["per_object"][o][s]["success_rate"] for o in result["per_object"]]
        ax.bar(np.arange(len(values)) + k * width, values, width, label=s)
    ax.set_xticks(np.arange(len(result["per_object"])) + 0.4 - width / 2)
    ax.set_xticklabels(list(result["per_object"]), rotation=30)
    ax.set_ylabel("success rate")
    ax.legend(fontsize=7)
    fig.tight_layout()
    write_png(out_dir / "strategies.png", fig)


def pearson_with_ci(x: np.ndarray, y: np.ndarray) -> tuple[float, tuple[float, float]]:
    """Pearson r and its 95 % interval (Fisher z)."""
    if np.std(x) == 0 or np.std(y) == 0:
        return float("nan"), (float("nan"), float("nan"))  # undefined for a constant
    r = float(np.corrcoef(x, y)[0, 1])
    n = len(x)
    if n < 4:
        return r, (float("nan"), float("nan"))
    z, se = np.arctanh(np.clip(r, -0.999999, 0.999999)), 1.0 / np.sqrt(n - 3)
    return r, (float(np.tanh(z - 1.96 * se)), float(np.tanh(z + 1.96 * se)))


def correlation_experiment(
    agent_name: str,
    object_name: str,
    seed: int,
    out_dir: Path,
    pairs: int = 40,
    repeats: int = 10,
    options: TrialRunOptions = DEFAULT_TRIAL_OPTIONS,
    goals: str = "uniform",
    success_at_tau: bool = False,
    stop_angle: float = 0.0,
) -> dict:
    """v_s(0) against success rate over (R_o(0), R_g) pairs, each repeated `repeats` times
    under domain randomisation (repeats share R_o(0) exactly, inside the paper's 0.3 rad bins).

    `goals`: "uniform" draws R_g uniformly on SO(3) (the paper); "stratified" puts pair k's
    goal at exactly (k + 1/2) pi / pairs rad from its R_o(0), about a random axis, so the pairs
    span easy to hard goals and the success rates vary even for an agent that reaches only
    near goals (with uniform goals, most of which lie beyond 1.5 rad, r is then undefined).
    `success_at_tau`: judge each trial after its 10 s (the paper's protocol). `stop_angle`
    [rad]: the agent stops while its estimate is this near the goal (0: never).
    """
    if goals not in ("uniform", "stratified"):
        raise ValueError(f"goals={goals!r} unknown; use uniform or stratified")
    agent = InHandAgent.load(agent_name)
    rng = np.random.default_rng(seed)
    grasps = load_grasps(agent.grasp_file(object_name), stable_only=True)
    encoder = ShapeEncoder(get_object(object_name))
    chosen = rng.integers(len(grasps), size=pairs)
    if goals == "uniform":
        goal_rotations = uniform_rotations(rng, pairs)
    else:  # hand frame = world frame below, so R_o(0) = R_HO of the grasp
        R_HO = np.stack([grasps[g].X_HO.rotation().matrix() for g in chosen])
        goal_rotations = rotations_at_angles(rng, R_HO, (np.arange(pairs) + 0.5) * np.pi / pairs)
    scores = []
    scripted = []
    for g, R_WG in zip(chosen, goal_rotations, strict=True):
        X_WO = RigidTransform(grasps[g].X_HO.rotation(), [0, 0, 0])  # hand frame = world frame
        table = score_grasps(
            agent.critic, encoder, [grasps[g]], X_WO, RotationMatrix(R_WG), np.zeros(1)
        )
        scores.append(table.best_value)
        scripted += [(int(g), R_WG)] * repeats
    outcomes = run_trials_parallel(
        agent,
        object_name,
        scripted,
        seed,
        options,
        success_at_timeout=success_at_tau,
        stop_angle=stop_angle,
    )
    success_rate = outcomes["success"].reshape(pairs, repeats).mean(axis=1)
    r, ci = pearson_with_ci(np.array(scores), success_rate)
    result = {
        "agent": agent.name,
        "object": object_name,
        "seed": seed,
        "goals": goals,
        "protocol": protocol_name(success_at_tau),
        "stop_angle": stop_angle,
        "pearson_r": r,
        "pearson_ci95": ci,
        "pairs": pairs,
        "repeats": repeats,
        "scores": scores,
        "success_rates": success_rate.tolist(),
    }
    out_dir = Path(out_dir)
    write_json(out_dir / "correlation.json", result)
    write_text(
        out_dir / "correlation.csv",
        "v_s0,success_rate\n"
        + "\n".join(f"{s:.6f},{p:.4f}" for s, p in zip(scores, success_rate, strict=False))
        + "\n",
    )
    write_text(
        out_dir / "correlation.md",
        f"| pairs | repeats | Pearson r | 95 % CI |\n|---|---|---|---|\n"
        f"| {pairs} | {repeats} | {r:.3f} | {ci[0]:.3f}-{ci[1]:.3f} |\n",
    )
    fig, ax = plt.subplots(figsize=(5, 4))
    ax.scatter(scores, success_rate, s=12)
    ax.set_xlabel("critic score v_s(0)")
    ax.set_ylabel("success rate")
    ax.set_title(f"{object_name}: Pearson r = {r:.2f}")
    fig.tight_layout()
    write_png(out_dir / "correlation.png", fig)
    return result
