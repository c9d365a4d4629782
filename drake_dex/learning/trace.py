"""`drake-dex inhand trace`: the grip over a trial, policy step by policy step.

Runs scripted one-goal trials (the evaluation's: a random stable grasp, a goal uniform on
SO(3) or in a band of angles, the tactile estimate only) with one env copy per trial, and
records at the start of every policy step what the policy does to the grasp:

- the true orientation's distance to the goal and the estimator's orientation error [rad];
- the joint targets' wind-up: |q_d - q| over the 12 joints [rad], and the grasp's own;
- the hand-object contacts (`analyze_contacts`): the summed normal force [N], the magnitude
  of the net contact force against the object's weight (about 1 while it is held still),
  the links in contact, the friction-cone use of the most loaded contact and the share of
  contacts at the cone's edge (sliding);
- how far the object has slid in the hand from where the grasp put it [m], and how far the
  tactile estimate says it has (from the vision estimate of its start: the offset a tactile
  planner's position cost reads), with the estimate's position error [m].

Each trial ends as a success, kept (held, not at the goal) or dropped. `write_trace` saves
the steps as CSV, medians and quartiles over the trials of each outcome as a PNG, and the
outcome counts with the medians at the start and at the end as JSON.
"""

from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from drake_dex.geometry import rotation_distance  # noqa: E402
from drake_dex.io import write_json, write_png, write_text  # noqa: E402
from drake_dex.learning.agent import InHandAgent  # noqa: E402
from drake_dex.learning.evaluation import (  # noqa: E402
    NO_ENV_OVERRIDES,
    TRIAL_POLICIES,
    TrialEnvOverrides,
    evaluation_env_config,
    evaluation_trials,
    make_trial_policy,
)
from drake_dex.learning.in_grasp import DEFAULT_IN_GRASP, InGraspConfig  # noqa: E402
from drake_dex.learning.inhand_env import SHAPES, InHandEnv  # noqa: E402
from drake_dex.learning.predictive_sampling import (  # noqa: E402
    DEFAULT_PREDICTIVE_SAMPLING,
    PredictiveSamplingConfig,
)
from drake_dex.learning.reach_following import (  # noqa: E402
    DEFAULT_REACH_FOLLOWING,
    ReachFollowingConfig,
)
from drake_dex.learning.replay import TrialReplay  # noqa: E402
from drake_dex.systems.contact_forces import analyze_contacts  # noqa: E402

GRAVITY = 9.81  # [m/s^2]
SLIDING_CONE_USE = 0.95
"""A contact whose |f_t| / (mu f_n) is above this is counted as sliding."""
MAX_TRACE_TRIALS = 64
"""One env copy a trial in one plant: more copies would only slow each step."""

QUANTITIES = {
    "goal_error_rad": "distance to goal [rad]",
    "estimator_error_rad": "estimator error [rad]",
    "squeeze_rad": "|q_d - q| [rad]",
    "normal_force_n": "summed normal force [N]",
    "net_force_over_weight": "|net contact force| / weight",
    "links_in_contact": "links in contact",
    "max_cone_use": "cone use, most loaded contact",
    "sliding_fraction": f"share of contacts at cone use > {SLIDING_CONE_USE}",
    "slip_m": "object slid in the hand [m]",
    "estimator_position_error_m": "estimator position error [m]",
    "estimated_slip_m": "slid, as estimated [m]",
    "friction_error": "|friction estimate - episode's|",
}
"""The per-step columns and their plot labels."""

OUTCOMES = ("success", "kept", "dropped")


@dataclass
class GripTrace:
    """`steps[name]` (trials, T) per quantity of QUANTITIES after each policy step, nan from
    the step that ended the trial; `time_s` (T,) the steps' end times; per trial its
    `outcome` (one of OUTCOMES) and `grasp_squeeze_rad`, |q_d - q| of its grasp."""

    time_s: np.ndarray
    steps: dict[str, np.ndarray]
    outcome: np.ndarray
    grasp_squeeze_rad: np.ndarray


@dataclass(frozen=True)
class _EpisodeConstants:
    """What `_step_values` needs of each copy that does not change within its trial."""

    hand_bodies: list[set]  # each copy's hand BodyIndex set
    friction: np.ndarray  # (N,) combined hand-object friction of the episode
    weight: np.ndarray  # (N,) [N] the object's weight with the episode's mass


def _contact_row(env: InHandEnv, constants: _EpisodeConstants) -> np.ndarray:
    """(N, 5) per copy: normal force, net force / weight, links in contact, max cone use,
    sliding share, from the plant's current contact results."""
    plant, context = env.plant, env.plant_context
    results = plant.get_contact_results_output_port().Eval(context)
    weight = constants.weight
    row = np.zeros((env.num_envs, 5))
    for k, body in enumerate(env.object_bodies):
        records = analyze_contacts(
            plant, context, results, body.index(), constants.hand_bodies[k], constants.friction[k]
        )
        if not records:
            continue
        normal = np.array([r.normal_force for r in records])
        cone = np.array([r.cone_use for r in records])
        net = np.sum([r.f_C_W for r in records], axis=0)
        row[k] = [
            normal.sum(),
            np.linalg.norm(net) / weight[k],
            len({r.link for r in records}),
            cone[np.argmax(normal)],
            np.mean(cone > SLIDING_CONE_USE),
        ]
    return row


def _step_values(env: InHandEnv, constants: _EpisodeConstants) -> dict:
    """Every copy's QUANTITIES at the end of the last policy step."""
    X_HO, R_HG, p_HO_start = env.privileged_state()
    X_HO_hat, _, p_HO_hat_start = env.estimated_state()
    squeeze, _ = env.squeeze_state()
    contact = _contact_row(env, constants)
    return {
        "goal_error_rad": rotation_distance(X_HO[:, :3, :3], R_HG),
        "estimator_error_rad": rotation_distance(X_HO[:, :3, :3], X_HO_hat[:, :3, :3]),
        "squeeze_rad": np.linalg.norm(squeeze, axis=1),
        "normal_force_n": contact[:, 0],
        "net_force_over_weight": contact[:, 1],
        "links_in_contact": contact[:, 2],
        "max_cone_use": contact[:, 3],
        "sliding_fraction": contact[:, 4],
        "slip_m": np.linalg.norm(X_HO[:, :3, 3] - p_HO_start, axis=1),
        "estimator_position_error_m": np.linalg.norm(X_HO[:, :3, 3] - X_HO_hat[:, :3, 3], axis=1),
        "estimated_slip_m": np.linalg.norm(X_HO_hat[:, :3, 3] - p_HO_hat_start, axis=1),
        "friction_error": np.abs(env.friction_estimate() - constants.friction),
    }


def trace_trials(
    agent_name: str,
    trials: int,
    seed: int,
    goal_angles: tuple[float, float] | None = None,
    policy: str = "agent",
    success_at_timeout: bool = False,
    in_grasp: InGraspConfig = DEFAULT_IN_GRASP,
    stop_angle: float = 0.0,
    progress: bool = True,
    replay: TrialReplay | None = None,
    reach_following: ReachFollowingConfig = DEFAULT_REACH_FOLLOWING,
    predictive_sampling: PredictiveSamplingConfig = DEFAULT_PREDICTIVE_SAMPLING,
    env_overrides: TrialEnvOverrides = NO_ENV_OVERRIDES,
) -> GripTrace:
    """Traces `trials` one-goal trials of the agent's object (see the module docstring).

    `policy`: one of TRIAL_POLICIES ("agent", "hold-still" or the scripted rotations, whose
    gains are `in_grasp`, the reach follower, `reach_following`, or the sampling planner,
    `predictive_sampling`); `success_at_timeout`:
    judged after the 10 s (the paper's protocol); `stop_angle` [rad]: the agent stops while
    its estimate is this near the goal (0: never); `replay`: also records the trials there
    (after the reset and every step) for a Meshcat replay; `env_overrides`: how the trials'
    env differs from the agent's (model tracking, vision noise, contact approximation).
    """
    if not 1 <= trials <= MAX_TRACE_TRIALS:
        raise ValueError(f"trials={trials} must be in 1..{MAX_TRACE_TRIALS} (one env copy each)")
    if policy not in TRIAL_POLICIES:
        raise ValueError(f"policy={policy!r} must be one of {TRIAL_POLICIES}")
    agent = InHandAgent.load(agent_name)
    if agent.object_name == SHAPES:
        raise ValueError(f"trace follows one object; {agent.name} is the shape agent")
    _, scripted = evaluation_trials(agent, agent.object_name, trials, seed, goal_angles)
    env_config = evaluation_env_config(
        agent,
        trials,
        seed,
        success_at_timeout,
        env_overrides,
    )
    env = InHandEnv(env_config)
    env.set_estimator_state(agent.estimator.state_dict())
    act = make_trial_policy(
        agent, env, policy, in_grasp, stop_angle, reach_following, predictive_sampling
    )
    env.set_coupling(0.0)
    env.set_trials(scripted)
    batch = env.reset(seed)
    constants = _EpisodeConstants(
        hand_bodies=[set(env.plant.GetBodyIndices(hand)) for hand in env.hand_instances],
        friction=env.contact_parameters()[0],
        weight=GRAVITY * np.array([b.get_mass(env.plant_context) for b in env.object_bodies]),
    )
    grasp_squeeze = np.linalg.norm(env.squeeze_state()[1], axis=1)
    rows: dict[str, list[np.ndarray]] = {name: [] for name in QUANTITIES}
    outcome = np.full(trials, "", dtype=object)
    running = np.ones(trials, bool)
    hold = np.zeros((trials, env.action_dim))
    if replay is not None:
        replay.record(env, running)
    bar = tqdm(total=trials, desc="trace", disable=not progress)
    while running.any():  # every trial ends: a drop, a success or its goal's timeout
        batch = env.step(hold if act is None else act(batch.policy_obs))
        ended = running & (batch.terminated | batch.truncated)
        success, drop = batch.info["success"].astype(bool), batch.info["drop"].astype(bool)
        outcome[ended & success] = "success"
        outcome[ended & drop] = "dropped"
        outcome[ended & ~success & ~drop] = "kept"
        running &= ~ended
        if replay is not None:
            replay.record(env, running)
        bar.update(int(ended.sum()))
        # An ended trial's copy has already been reset into a new episode: not recorded.
        for name, value in _step_values(env, constants).items():
            rows[name].append(np.where(running, value, np.nan))
    bar.close()
    env.close()
    return GripTrace(
        time_s=env.config.policy_period * np.arange(1, len(rows["slip_m"]) + 1),
        steps={name: np.stack(values, axis=1) for name, values in rows.items()},
        outcome=outcome.astype(str),
        grasp_squeeze_rad=grasp_squeeze,
    )


def _last_finite(values: np.ndarray) -> np.ndarray:
    """(trials,) each row's last recorded value."""
    recorded = np.isfinite(values)
    last = recorded.shape[1] - 1 - np.argmax(recorded[:, ::-1], axis=1)
    return values[np.arange(len(values)), last]


def trace_summary(trace: GripTrace) -> dict:
    """Outcome counts; per outcome, each quantity's median over the trials after the first
    policy step and at the last recorded step, and the grasps' |q_d - q|."""
    summary: dict = {"trials": len(trace.outcome)}
    for outcome in OUTCOMES:
        rows = trace.outcome == outcome
        group: dict = {"trials": int(rows.sum())}
        if rows.any():
            group["grasp_squeeze_rad_median"] = float(np.median(trace.grasp_squeeze_rad[rows]))
            for name, values in trace.steps.items():
                group[name] = {
                    "start_median": float(np.median(values[rows, 0])),
                    "end_median": float(np.median(_last_finite(values[rows]))),
                }
        summary[outcome] = group
    return summary


def step_quartiles(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For (trials, steps) values, NaN after a trial ended: the steps drawn (those with at
    least two trials still running, or every recorded step of a lone trial) and the 25th,
    50th and 75th percentiles over the trials there, (3, steps drawn)."""
    running = np.sum(np.isfinite(values), axis=0)
    alive = (running >= min(2, len(values))) & (running > 0)
    if not alive.any():
        return alive, np.zeros((3, 0))
    return alive, np.nanpercentile(values[:, alive], [25, 50, 75], axis=0)


def _plot(trace: GripTrace, path: Path, title: str) -> Path:
    names = list(QUANTITIES)
    columns = 3
    fig, axes = plt.subplots(
        int(np.ceil(len(names) / columns)), columns, figsize=(13, 12), sharex=True
    )
    colors = {"success": "tab:green", "kept": "tab:blue", "dropped": "tab:red"}
    for ax, name in zip(axes.flat, names, strict=False):
        for outcome in OUTCOMES:
            rows = trace.outcome == outcome
            alive, (low, median, high) = step_quartiles(trace.steps[name][rows])
            if not alive.any():
                continue
            t = trace.time_s[alive]
            ax.plot(t, median, color=colors[outcome], label=f"{outcome} ({rows.sum()})")
            ax.fill_between(t, low, high, color=colors[outcome], alpha=0.2)
        ax.set_ylabel(QUANTITIES[name], fontsize=9)
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    for ax in axes.flat[len(names) :]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=8)
    fig.suptitle(title + " (median and quartiles over the trials)", fontsize=10)
    fig.tight_layout()
    return write_png(path, fig, dpi=90)


def write_trace(
    trace: GripTrace, out_dir: Path, title: str, metadata: dict | None = None
) -> tuple[dict[str, Path], dict]:
    """Writes `trace.csv` (one row per trial and recorded step), `trace.png`, and
    `trace_summary.json` (`trace_summary` with `metadata`, e.g. how the trials were run);
    returns the files and that summary."""
    out_dir = Path(out_dir)
    names = list(QUANTITIES)
    lines = [",".join(["trial", "outcome", "time_s", *names])]
    for i, outcome in enumerate(trace.outcome):
        for t in np.flatnonzero(np.isfinite(trace.steps[names[0]][i])):
            values = ",".join(f"{trace.steps[name][i, t]:.6g}" for name in names)
            lines.append(f"{i},{outcome},{trace.time_s[t]:.3f},{values}")
    summary = trace_summary(trace) | (metadata or {})
    files = {
        "csv": write_text(out_dir / "trace.csv", "\n".join(lines) + "\n"),
        "png": _plot(trace, out_dir / "trace.png", title),
        "json": write_json(out_dir / "trace_summary.json", summary),
    }
    return files, summary
