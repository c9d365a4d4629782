"""`drake-dex inhand reach`: the in-grasp reach (`drake_dex.learning.in_grasp_reach`) on the
trials `inhand eval` runs, the same grasps and goals in the same order, and, with `--follow`,
the reach follower (`drake_dex.learning.reach_following`) in simulation on the same trials:
whether the walks the reach finds also hold the object; with `--sample`, the sampling planner
(`drake_dex.learning.predictive_sampling`), which plans with the simulator instead."""

from dataclasses import asdict, dataclass

import numpy as np

from drake_dex.learning.agent import InHandAgent
from drake_dex.learning.evaluation import (
    TrialRunOptions,
    by_goal_angle,
    evaluation_trials,
    goal_angles_from_grasps,
    run_trials_parallel,
    summarize,
    wilson_interval,
)
from drake_dex.learning.in_grasp_reach import DEFAULT_REACH, InGraspReach, Reach, ReachConfig
from drake_dex.learning.inhand_env import SHAPES
from drake_dex.learning.predictive_sampling import (
    DEFAULT_PREDICTIVE_SAMPLING,
    PREDICTIVE_SAMPLING,
    PredictiveSamplingConfig,
)
from drake_dex.learning.reach_following import (
    DEFAULT_REACH_FOLLOWING,
    REACH_FOLLOWING,
    ReachFollowingConfig,
)
from drake_dex.objects import get_object
from drake_dex.parallel import parallel_map
from drake_dex.planning.grasp import load_grasps


@dataclass(frozen=True)
class ReachChunk:
    """Trials (grasp index, R_HG) of one object's grasp file, walked in one worker."""

    object_name: str
    grasp_file: str
    config: ReachConfig
    trials: tuple[tuple[int, np.ndarray], ...]


_REACHES: dict[tuple[str, ReachConfig], InGraspReach] = {}


def run_reach_chunk(chunk: ReachChunk) -> list[Reach]:
    """`InGraspReach.reach` on each trial (a worker builds each object's plant once)."""
    key = (chunk.object_name, chunk.config)
    if key not in _REACHES:
        _REACHES[key] = InGraspReach(get_object(chunk.object_name), chunk.config)
    grasps = load_grasps(chunk.grasp_file, stable_only=True)
    return [_REACHES[key].reach(grasps[g], R_HG) for g, R_HG in chunk.trials]


def reach_trials(
    agent_name: str,
    trials: int,
    seed: int,
    goal_angles: tuple[float, float] | None = None,
    config: ReachConfig = DEFAULT_REACH,
    workers: int = 2,
    progress: bool = True,
    follow: TrialRunOptions | None = None,
    following: ReachFollowingConfig = DEFAULT_REACH_FOLLOWING,
    sample: TrialRunOptions | None = None,
    sampling: PredictiveSamplingConfig = DEFAULT_PREDICTIVE_SAMPLING,
    first_trials: int | None = None,
) -> tuple[dict, list[dict]]:
    """The reach on the trials that `inhand eval` runs with the same agent, trials, seed and
    goal angles (the same grasps and goals, in the same order): a summary (the reachable
    rate with its 95 % interval, by goal angle too) and one row per trial. With `follow`
    (how to run the trials), also the reach follower with `following` in simulation on the
    same trials: `followed_success_rate`, `followed_drop_rate` (each with its interval) and
    by goal angle, and the columns `followed_success`, `followed_drop`. With `sample`, the
    same for the sampling planner with `sampling` (`sampled_*`), which plans with the
    simulator instead of the walk. With `first_trials`, only the first that many of the
    `trials` drawn are run: a smaller run on the same trials (grasps, goals and chunks) as
    the first rows of the full one, to pair with it (`paired_comparison(allow_subset=True)`)."""
    if trials < 1:
        raise ValueError(f"trials must be at least 1; got {trials}")
    if first_trials is not None and not 1 <= first_trials <= trials:
        raise ValueError(f"first_trials={first_trials} must be in 1..trials={trials}")
    agent = InHandAgent.load(agent_name)
    if agent.object_name == SHAPES:
        raise ValueError(f"the reach follows one object; {agent.name} is the shape agent")
    grasps, scripted = evaluation_trials(agent, agent.object_name, trials, seed, goal_angles)
    scripted = scripted[:first_trials]
    grasp_file = agent.grasp_file(agent.object_name)
    size = 8
    chunks = [
        ReachChunk(agent.object_name, str(grasp_file), config, tuple(scripted[i : i + size]))
        for i in range(0, len(scripted), size)
    ]
    parts = parallel_map(
        run_reach_chunk, chunks, workers=workers, description="reach", progress=progress
    )
    reaches = [reach for part in parts for reach in part]
    reachable = np.array([r.reached for r in reaches])
    angles = goal_angles_from_grasps(grasps, scripted)
    rows = [
        {
            "trial": t,
            "grasp": g,
            "goal_angle_rad": float(angles[t]),
            "reachable": int(r.reached),
            "turned_rad": r.turned_rad,
            "needed_rad": r.needed_rad,
        }
        for t, ((g, _), r) in enumerate(zip(scripted, reaches, strict=True))
    ]
    summary = {
        "agent": agent.name,
        "object": agent.object_name,
        "seed": seed,
        "trials": len(scripted),
        "drawn_trials": trials,
        "goals": "uniform" if goal_angles is None else list(goal_angles),
        "reachable_rate": float(reachable.mean()),
        "reachable_rate_ci95": wilson_interval(int(reachable.sum()), len(scripted)),
        "by_goal_angle": by_goal_angle({"reachable": reachable}, angles),
        "config": asdict(config),
    }
    privileged = [
        ("followed", "following", REACH_FOLLOWING, follow, "reach_following", following),
        ("sampled", "sampling", PREDICTIVE_SAMPLING, sample, "predictive_sampling", sampling),
    ]
    for prefix, name, policy, options, keyword, settings in privileged:
        if options is None:
            continue
        outcomes = run_trials_parallel(
            agent, agent.object_name, scripted, seed, options, policy=policy, **{keyword: settings}
        )
        columns = zip(
            rows,
            outcomes["success"],
            outcomes["drop"],
            outcomes["estimator_rotation_error"],
            strict=True,
        )
        for t, (row, success, drop, estimator_error) in enumerate(columns):
            row[f"{prefix}_success"], row[f"{prefix}_drop"] = int(success), int(drop)
            row[f"{prefix}_estimator_rotation_error_rad"] = float(estimator_error)
            row[f"{prefix}_friction_error"] = float(outcomes["friction_error"][t])
            row[f"{prefix}_steps"] = int(outcomes["steps"][t])
            if "gait_steps" in outcomes:  # the planner's steps whose cheapest sequence was a gait
                row[f"{prefix}_gait_steps"] = int(outcomes["gait_steps"][t])
        rates = summarize(outcomes)
        figures = ("success_rate", "success_rate_ci95", "drop_rate", "drop_rate_ci95")
        for figure in (*figures, "estimator_rot_err_median_rad"):
            summary[f"{prefix}_{figure}"] = rates[figure]
        summary[f"{prefix}_friction_error_median"] = float(np.median(outcomes["friction_error"]))
        summary[f"{prefix}_by_goal_angle"] = by_goal_angle(
            {"success": outcomes["success"], "drop": outcomes["drop"]}, angles
        )
        if "gait_steps" in outcomes:
            fraction = outcomes["gait_steps"].sum() / outcomes["steps"].sum()
            summary[f"{prefix}_gait_step_fraction"] = float(fraction)
        summary[f"{name}_config"] = asdict(settings)
        summary.update(options.env_overrides.summary(f"{prefix}_"))
    return summary, rows
