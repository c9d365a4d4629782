"""`drake-dex inhand fit-estimator`: refit an agent's tactile pose estimator to the agent's own
trials, in DAgger rounds.

In training, the estimator only sees the curriculum's goals (at most 0.8 rad away for the
cuboid agents), while the issue evaluates on goals uniform on SO(3), where the agent turns
the object further and differently. Each round here runs trials like `inhand eval`'s (a
stable grasp and a goal each, the agent acting on the current estimate, with its stop), on
seeds of its own, and records what the env's estimator saw and the true poses
(`PoseSequences`). The sequences of all rounds so far (DAgger's aggregate) are cut into
windows of `window` steps and fitted with the training's loss (`fit_sequences`), and the
next round runs the new weights. A round's end-of-trial error is therefore that of the
previous round's estimator on trials it was not fitted to.

With `policy`, a scripted policy acts instead of the agent: the sampling planner
(`predictive-sampling`, with `predictive_sampling`; with its `tactile_estimate` it acts on
the current estimate, so the rounds are DAgger for the planner's motion, which turns the
object faster than the agents do).

Only `estimator.pt` changes; the actor and critic are the agent's. Copies whose trial ended
keep running unscripted episodes (the agent's training goals) until their chunk's last trial
ends; those steps are recorded too.
"""

import shutil
from dataclasses import asdict, dataclass, field, fields, replace
from functools import partial
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from drake_dex.io import atomic_write, write_json, write_png, write_rows_csv  # noqa: E402
from drake_dex.learning.agent import InHandAgent  # noqa: E402
from drake_dex.learning.batched_env import StepBatch  # noqa: E402
from drake_dex.learning.estimator import (  # noqa: E402
    PoseEstimator,
    PoseSequences,
    fit_sequences,
    make_optimizer,
)
from drake_dex.learning.evaluation import (  # noqa: E402
    DEFAULT_TRIAL_OPTIONS,
    TrialChunk,
    TrialRunOptions,
    check_trial_policy,
    draw_trials,
    run_trial_chunk,
    summarize,
    trial_chunks,
)
from drake_dex.learning.inhand_env import SHAPES  # noqa: E402
from drake_dex.learning.predictive_sampling import (  # noqa: E402
    PREDICTIVE_SAMPLING,
    PredictiveSamplingConfig,
)
from drake_dex.planning.grasp import load_grasps  # noqa: E402

__all__ = [
    "EstimatorRefitOptions",
    "record_chunk",
    "refit_estimator",
    "window_sequences",
]

SEQUENCE_KEYS = (
    "estimator/z",
    "estimator/shape",
    "estimator/true_pose",
    "estimator/pose_before",
    "estimator/state_before",
)
"""The info arrays `PoseSequences.from_rollout` reads."""


@dataclass(frozen=True)
class EstimatorRefitOptions:
    """The rounds, the trials of each, and the fit."""

    rounds: int = 3
    trials: int = 384  # per round
    epochs: int = 4  # passes over all rounds' sequences after each round
    window: int = 100  # [policy steps] length of a training sequence
    goal_angles: tuple[float, float] | None = None  # None: goals uniform on SO(3)
    success_at_timeout: bool = True  # each trial runs its goal's full 10 s unless dropped
    stop_angle: float = 0.0  # [rad] the agent stops while its estimate is this near (0: off)
    policy: str = "agent"  # who acts in the trials: one of evaluation.TRIAL_POLICIES
    predictive_sampling: PredictiveSamplingConfig = field(  # the planner's, as policy
        default_factory=PredictiveSamplingConfig
    )

    def __post_init__(self) -> None:
        for name in ("rounds", "trials", "epochs", "window"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be at least 1; got {getattr(self, name)}")
        check_trial_policy(self.policy, self.stop_angle)


def window_sequences(sequences: PoseSequences, window: int) -> PoseSequences:
    """Each sequence cut into consecutive windows of `window` steps (the remainder dropped);
    each window starts from the env's recorded state, as every `PoseSequences` does."""
    num_steps = sequences.true_pose.shape[1]
    if not 1 <= window <= num_steps:
        raise ValueError(f"window={window} must lie in [1, {num_steps}] (the recorded steps)")
    starts = range(0, num_steps - window + 1, window)

    def window_at(t: int) -> PoseSequences:
        return PoseSequences(
            **{
                f.name: None if value is None else value[:, t : t + window]
                for f in fields(PoseSequences)
                for value in [getattr(sequences, f.name)]
            }
        )

    return PoseSequences.concatenate([window_at(t) for t in starts])


def record_chunk(chunk: TrialChunk) -> tuple[dict[str, np.ndarray], PoseSequences]:
    """The chunk's outcomes (`run_scripted`'s) and one sequence per env copy of everything
    its estimator saw until the chunk's last trial ended."""
    steps: list[StepBatch] = []
    outcomes = run_trial_chunk(chunk, on_step=steps.append)
    info = {key: np.stack([batch.info[key] for batch in steps]) for key in SEQUENCE_KEYS}
    done = np.stack([batch.terminated | batch.truncated for batch in steps])
    return outcomes, PoseSequences.from_rollout(info, done)


def _plot_rounds(path: Path, rows: list[dict], agent_name: str) -> Path:
    fig, ax = plt.subplots(figsize=(5.5, 3.5))
    rounds = [row["round"] for row in rows]
    ax.plot(rounds, [r["error_median_rad"] for r in rows], "o-", label="all trials")
    ax.plot(rounds, [r["error_median_held_rad"] for r in rows], "s--", label="kept the object")
    ax.axhline(0.3, color="gray", lw=0.8, ls=":", label="target 0.3 rad")
    ax.set_xticks(rounds)
    ax.set_xlabel("round (0: the agent's estimator)")
    ax.set_ylabel("median rotation error at trial end [rad]")
    ax.set_title(f"{agent_name}: estimator refit on its own trials", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return write_png(path, fig)


def _write_round(out_dir: Path, estimator: PoseEstimator, summary: dict) -> None:
    """The refit so far: weights, CSV and PNG of the rounds, and the summary JSON."""
    rows = summary["rounds_measured"]
    atomic_write(out_dir / "estimator.pt", partial(torch.save, estimator.state_dict()), True)
    write_rows_csv(out_dir / "estimator_refit.csv", rows)
    _plot_rounds(out_dir / "estimator_refit.png", rows, summary["agent"])
    write_json(out_dir / "estimator_refit.json", summary)


def refit_estimator(
    agent_name: str,
    out_dir: Path,
    seed: int,
    options: EstimatorRefitOptions = EstimatorRefitOptions(),
    run_options: TrialRunOptions = DEFAULT_TRIAL_OPTIONS,
) -> dict:
    """Writes `out_dir`: the agent with its estimator refit in `options.rounds` rounds
    (`estimator.pt`; `agent.pt` and `config.yaml` copied), one CSV row per round
    (`estimator_refit.csv`: the round's trials run with the estimator before its fit, and the
    fit's training losses), a plot of the error per round (`estimator_refit.png`) and a
    summary (`estimator_refit.json`). Everything is rewritten, atomically, after each round.

    Row `rounds` measures the last fit on fresh trials, without fitting again.
    """
    if run_options.env_overrides.model_tracking is not None:
        raise ValueError(
            "fit-estimator refits the learned estimator to its own estimates; with "
            "model_tracking the trials' estimates are the tracker's"
        )
    agent = InHandAgent.load(agent_name)
    if agent.object_name == SHAPES:
        raise ValueError(f"fit-estimator needs an agent of one object; {agent.name} is not")
    out_dir = Path(out_dir)
    if out_dir.resolve() == agent.folder.resolve():
        raise ValueError(f"out_dir {out_dir} is the agent's own folder; name a new agent")
    grasps = load_grasps(agent.grasp_file(agent.object_name), stable_only=True)
    config = replace(agent.estimator.config, num_epochs=options.epochs)
    estimator = PoseEstimator(config)
    estimator.load_state_dict(agent.estimator.state_dict())
    optimizer = make_optimizer(estimator)
    fit_rng = np.random.default_rng([seed, options.rounds])
    collected: list[PoseSequences] = []
    rows: list[dict] = []
    out_dir.mkdir(parents=True, exist_ok=True)
    for name in ("agent.pt", "config.yaml"):
        shutil.copyfile(agent.folder / name, out_dir / name)
    summary = {
        "agent": agent.name,
        "refit_agent": out_dir.name,
        "seed": seed,
        "rounds": options.rounds,
        "trials_per_round": options.trials,
        "epochs": options.epochs,
        "window": options.window,
        "goals": "uniform" if options.goal_angles is None else list(options.goal_angles),
        "success_at_timeout": options.success_at_timeout,
        "stop_angle": options.stop_angle,
        "policy": options.policy,
    }
    if options.policy == PREDICTIVE_SAMPLING:
        summary["predictive_sampling"] = asdict(options.predictive_sampling)
    for round_index in range(options.rounds + 1):
        round_seed = int(np.random.SeedSequence([seed, round_index]).generate_state(1)[0])
        scripted = draw_trials(
            grasps, options.trials, np.random.default_rng(round_seed), options.goal_angles
        )
        chunks = trial_chunks(
            agent,
            agent.object_name,
            scripted,
            round_seed,
            run_options,
            success_at_timeout=options.success_at_timeout,
            stop_angle=options.stop_angle,
            policy=options.policy,
            predictive_sampling=options.predictive_sampling,
            estimator_state={k: v.clone() for k, v in estimator.state_dict().items()},
        )
        results = run_options.map(record_chunk, chunks, f"round {round_index} trials")
        outcomes = {key: np.concatenate([r[0][key] for r in results]) for key in results[0][0]}
        measured = summarize(outcomes)
        row = {
            "round": round_index,
            "trials": measured["trials"],
            "success_rate": measured["success_rate"],
            "drop_rate": measured["drop_rate"],
            "error_median_rad": measured["estimator_rot_err_median_rad"],
            "error_median_held_rad": measured["estimator_rot_err_median_rad_held"],
        }
        if round_index < options.rounds:
            collected.extend(window_sequences(r[1], options.window) for r in results)
            sequences = PoseSequences.concatenate(collected)
            stats = fit_sequences(estimator, optimizer, sequences, fit_rng)
            row["sequences"] = len(sequences.true_pose)
            row["fit_rotation_error_rad"] = stats["estimator/rotation_error"]
            row["fit_position_error_m"] = stats["estimator/position_error"]
            row["fit_loss"] = stats["estimator/loss"]
        rows.append(row)
        _write_round(out_dir, estimator, summary | {"rounds_measured": rows})
    return summary | {"rounds_measured": rows}
