"""`InHandAgent`: a trained actor, two-head critic and pose estimator with their config,
loaded from `models/agents/<name>/`; and the export from a training run into that folder.

Folder contents: `agent.pt` (actor + critic, float32), `estimator.pt`, `config.yaml`
(InHandTrainConfig), `progress.csv` (training log) and `learning_curve.png`.
"""

import shutil
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from pydrake.common.yaml import yaml_load_typed  # noqa: E402

from drake_dex.assets import agent_folder  # noqa: E402
from drake_dex.geometry import from_6d, rotation_angle  # noqa: E402
from drake_dex.io import atomic_write, write_png, write_text  # noqa: E402
from drake_dex.learning.checkpoints import (  # noqa: E402
    load_agent_export,
    load_checkpoint,
    save_agent_export,
)
from drake_dex.learning.estimator import PoseEstimator  # noqa: E402
from drake_dex.learning.networks import Actor, TwoHeadCritic  # noqa: E402
from drake_dex.learning.train_inhand import InHandTrainConfig  # noqa: E402
from drake_dex.observation import CRITIC_OBS_DIM, POLICY_OBS_DIM, SLICES  # noqa: E402


@dataclass
class InHandAgent:
    """A deployable in-hand agent."""

    name: str
    actor: Actor
    critic: TwoHeadCritic
    estimator: PoseEstimator
    config: InHandTrainConfig
    folder: Path
    """Where it was loaded from (worker processes load it again from here)."""

    @property
    def object_name(self) -> str:
        return self.config.env.object

    def grasp_file(self, object_name: str) -> Path:
        """The candidate grasps of `object_name`: for the agent's own object, the set it
        trained on; for any other, `<object_name>.npz` beside that set."""
        own = self.config.env.grasp_path()
        if object_name == self.config.env.object and own.is_file():
            return own
        return own.parent / f"{object_name}.npz"

    @classmethod
    def load(cls, name_or_dir: str | Path) -> "InHandAgent":
        """Loads `models/agents/<name>/` (or a folder path); errors list the known agents."""
        folder = agent_folder(name_or_dir)
        export = load_agent_export(folder / "agent.pt")
        config = yaml_load_typed(
            schema=InHandTrainConfig,
            data=(folder / "config.yaml").read_text(),
            defaults=InHandTrainConfig(),
        )
        if (
            export.actor.spec["obs_dim"] != POLICY_OBS_DIM
            or export.critic.spec["obs_dim"] != CRITIC_OBS_DIM
        ):
            raise ValueError(
                f"agent {folder} expects observations of sizes {export.actor.spec['obs_dim']} / "
                f"{export.critic.spec['obs_dim']}; this code builds "
                f"{POLICY_OBS_DIM} / {CRITIC_OBS_DIM}"
            )
        estimator = PoseEstimator(config.env.estimator)
        estimator.load_state_dict(torch.load(folder / "estimator.pt", weights_only=True))
        estimator.eval()
        return cls(folder.name, export.actor, export.critic, estimator, config, folder.resolve())

    @torch.no_grad()
    def act(self, policy_obs: np.ndarray) -> np.ndarray:
        """Deterministic actions (the clipped mean) for (N, 353) observations."""
        return self.actor.deterministic_action(
            torch.as_tensor(policy_obs, dtype=torch.float32)
        ).numpy()

    @torch.no_grad()
    def values(self, critic_obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(v_dense, v_sparse) for (N, 374) critic observations."""
        v_d, v_s = self.critic(torch.as_tensor(critic_obs, dtype=torch.float32))
        return v_d.numpy(), v_s.numpy()


def estimated_goal_distance(policy_obs: np.ndarray) -> np.ndarray:
    """(N,) the angle [rad] of R_OG, the goal relative to the estimated orientation, read from
    (N, 353) policy observations: how far the policy believes it is from the goal."""
    return rotation_angle(from_6d(np.asarray(policy_obs, float)[:, SLICES.goal]))


def check_stop_angle(stop_angle: float) -> None:
    """A clear error for a stop angle outside (0, pi)."""
    if not 0.0 < stop_angle < np.pi:
        raise ValueError(f"stop_angle={stop_angle} must lie in (0, pi) [rad]")


class StopAtGoal:
    """A policy that stops (holds its joint targets: zero deltas) while the estimate is within
    `stop_angle` [rad] of the goal, the paper's "stop when the estimate reaches the goal"
    judged at every step: if the estimate drifts out again, the policy acts again. It sees
    only the policy observation, as the policy does."""

    def __init__(self, policy, stop_angle: float):
        check_stop_angle(stop_angle)
        self._policy, self.stop_angle = policy, float(stop_angle)

    def __call__(self, policy_obs: np.ndarray) -> np.ndarray:
        actions = np.array(self._policy(policy_obs), dtype=float)
        actions[estimated_goal_distance(policy_obs) < self.stop_angle] = 0.0
        return actions


def export_agent(run_dir: Path, out_dir: Path) -> Path:
    """Writes a run's latest checkpoint as a committed agent folder (small, float32)."""
    run_dir, out_dir = Path(run_dir), Path(out_dir)
    checkpoint = run_dir / "checkpoint.pt"
    if not checkpoint.is_file():
        raise FileNotFoundError(f"no checkpoint in {run_dir}")
    config = yaml_load_typed(
        schema=InHandTrainConfig,
        data=(run_dir / "train_config.yaml").read_text(),
        defaults=InHandTrainConfig(),
    )
    ppo = config.ppo
    actor = Actor(
        POLICY_OBS_DIM,
        12,
        ppo.actor_hidden_sizes,
        action_bound=ppo.action_bound,
        init_log_std=ppo.init_log_std,
        obs_clip=ppo.obs_clip,
    )
    critic = TwoHeadCritic(CRITIC_OBS_DIM, ppo.critic_hidden_sizes, obs_clip=ppo.obs_clip)
    optimizer = torch.optim.Adam([*actor.parameters(), *critic.parameters()])
    progress = load_checkpoint(
        checkpoint,
        actor=actor,
        critic=critic,
        optimizer=optimizer,
        torch_generator=torch.Generator(),
    )
    estimator_state = progress.callback_states[0]["estimator"]
    out_dir.mkdir(parents=True, exist_ok=True)
    save_agent_export(out_dir / "agent.pt", actor=actor, critic=critic, config=ppo)
    atomic_write(out_dir / "estimator.pt", lambda f: torch.save(estimator_state, f), binary=True)
    shutil.copyfile(run_dir / "train_config.yaml", out_dir / "config.yaml")
    _copy_progress_until(run_dir / "progress.csv", out_dir / "progress.csv", progress.iteration)
    plot_learning_curve(out_dir / "progress.csv", out_dir / "learning_curve.png")
    return out_dir


def _copy_progress_until(source: Path, target: Path, iterations: int) -> None:
    """The training log's rows of the exported checkpoint's first `iterations` iterations
    (a run that went on after its last checkpoint logged rows the weights never saw)."""
    lines = source.read_text().splitlines(keepends=True)
    write_text(target, "".join(lines[: 1 + iterations]))


def read_progress(progress_csv: Path) -> dict[str, np.ndarray]:
    """A training log's columns as float arrays (NaN where a row has no value)."""
    import csv

    with open(progress_csv) as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{progress_csv} has no rows")
    return {name: np.array([float(r[name] or "nan") for r in rows]) for name in rows[0]}


def _smoothed(values: np.ndarray, window: int = 10) -> np.ndarray:
    """Moving average over `window` rows (NaNs replaced by the mean), length len - window + 1."""
    finite = np.where(np.isfinite(values), values, np.nanmean(values))
    return np.convolve(finite, np.ones(window) / window, mode="valid")


def plot_learning_curve(progress_csv: Path, path: Path) -> Path:
    """Success rate, drops, returns, curriculum, estimator error, learning rate and the
    imitation loss (empty for a run without a teacher) against environment steps."""
    log = read_progress(progress_csv)
    steps = log["charts/env_steps"] / 1e6
    fig, axes = plt.subplots(2, 4, figsize=(18, 7), sharex=True)
    for ax, (name, label) in zip(
        axes.ravel(),
        [
            ("charts/success_rate", "success rate per judged goal"),
            ("info/drop", "drops per step"),
            ("charts/reward_dense", "mean dense reward per step"),
            ("charts/goal_max_angle", "curriculum: max goal angle [rad]"),
            ("estimator/rotation_error", "estimator rotation error [rad]"),
            ("reward/rotation", "rotation reward per step"),
            ("charts/learning_rate", "learning rate"),
            ("losses/imitation_loss", "imitation loss (sum over joints)"),
        ],
        strict=True,
    ):
        values = log.get(name, np.full(len(steps), np.nan))
        ax.plot(steps, values, ".", ms=2, alpha=0.4)
        if len(values) >= 10 and np.isfinite(values).any():  # (a run without a teacher: none)
            ax.plot(steps[9:], _smoothed(values), lw=1.5)
        ax.set_title(label, fontsize=10)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("environment steps [millions]")
    fig.tight_layout()
    return write_png(path, fig)


TRAINING_RUN_COLUMNS = (
    ("charts/success_rate", "success rate per judged goal"),
    ("info/drop", "drops per step"),
    ("reward/rotation", "rotation reward per step"),
    ("estimator/rotation_error", "estimator rotation error (fit) [rad]"),
)


def plot_training_runs(runs: dict[str, Path], path: Path, window: int = 40) -> Path:
    """Several runs' training logs against environment steps, each smoothed over `window`
    iterations: success, drops, rotation reward and the estimator's fitted error."""
    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    colors = plt.cm.tab20(np.linspace(0, 1, 20))  # distinct for up to 20 runs
    for index, (label, progress_csv) in enumerate(runs.items()):
        log = read_progress(progress_csv)
        steps = log["charts/env_steps"]
        if len(steps) < window:
            raise ValueError(f"run {label!r} has {len(steps)} rows; smoothing needs {window}")
        for ax, (name, _) in zip(axes.ravel(), TRAINING_RUN_COLUMNS, strict=True):
            ax.plot(
                steps[window - 1 :],
                _smoothed(log[name], window),
                lw=1.2,
                label=label,
                color=colors[index % len(colors)],
            )
    for ax, (_, title) in zip(axes.ravel(), TRAINING_RUN_COLUMNS, strict=True):
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("environment steps")
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    return write_png(path, fig)
