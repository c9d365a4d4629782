"""PPO with a two-head critic (dense and sparse reward), in one readable loop (CleanRL style).

Each iteration: a rollout of `rollout_steps` over the env's N environments; separate GAE for
the dense and the sparse reward, each with its own value head (v_dense, v_sparse), discount and
lambda; the policy advantage is the normalised `adv_dense + sparse_weight * adv_sparse`; then
`num_epochs` passes of minibatch updates of the clipped surrogate, both value losses, an
entropy bonus and a bounds loss on the action means, with Adam and a learning rate adapted to
the measured KL (rl_games' "adaptive" schedule, checked after every epoch).

With a teacher in the rollout workers (see `drake_dex.learning.rollout.Teacher`), the loss also
has `imitation_coef` times the squared distance of the action means from the teacher's actions
in the states the student visited (DAgger's labels, as in teacher-student distillation of
privileged in-hand policies); the student still acts, so the PPO terms stay on-policy. The
imitation minibatches are drawn from the last `imitation_replay_rollouts` rollouts
(`ImitationReplay`: DAgger's aggregated data set, kept to a window). When the teacher drives
the copies it labels (`RolloutInfo.driven`), their steps are behaviour-cloning data: they
enter the imitation replay, the observation normalisers and the estimator's fit, and are left
out of everything else (advantage normalisation, the PPO minibatches, the episode, reward,
success and info statistics, which are the student's).

Rollouts come from `drake_dex.learning.rollout`: inside the workers of a
`SubprocessBatchedEnv` / `RayBatchedEnv` (each with a copy of the actor), else in this
process. Actions are samples of the Gaussian policy (the noise optionally AR(1)-correlated over
an env's steps, `noise_correlation`), drawn from a generator seeded by (seed, iteration), and
clipped to +-action_bound before the env sees them; the stored log-probability is that of the
unclipped sample (as with gymnasium's ClipAction wrapper in CleanRL). Values are computed here,
in one batch per rollout. Observation normalisers
are updated from each rollout after that iteration's update, so a rollout and the update that
consumes it see the same normalisation (the PPO ratio starts at 1).

Columns of `progress.csv` (NaN where an iteration has nothing to average):
    iteration                       0-based index of the iteration
    charts/env_steps                transitions collected so far
    charts/learning_rate            the KL-adapted rate after this iteration's update
    charts/steps_per_s              transitions per second of wall time (rollout + update)
    charts/success_rate             sum of info["success"] / number of judged attempts, over the
                                    steps where info["success_evaluated"] (default: episode ends)
    charts/teacher_success_rate     the same over the steps the teacher drove (NaN: none)
    charts/episode_return           mean dense + sparse return of the episodes that ended
    charts/episode_length           their mean length in steps
    charts/episodes                 how many ended
    charts/reward_dense, _sparse    mean reward per step
    charts/action_std               mean policy standard deviation
    losses/pg_loss, v_dense_loss, v_sparse_loss, entropy, bounds_loss, approx_kl, clipfrac,
    grad_norm                       means over all minibatch updates of the iteration
    losses/imitation_loss           mean squared distance of the action means from the
                                    teacher's actions, on the replayed states (only with a
                                    teacher)
    losses/explained_variance_dense, _sparse   of each value head on its GAE returns
    reward/<term>, info/<key>       means over the rollout of the env's (N,) info arrays
                                    (of their finite values: nan marks "none yet")
    <callback scalars>              as returned by `TrainCallback.on_rollout_end`

Outputs in `run_dir`: `progress.csv` (one row per iteration), `config.yaml`, `checkpoint.pt`
(see `drake_dex.learning.checkpoints`) and TensorBoard events when tensorboard is installed.
If `checkpoint.pt` exists, `train` resumes from it.

Reproducibility: the same config, seed and (deterministic) env give identical progress rows,
except `charts/steps_per_s`. The envs are reset at the start of every `train` call and at every
iteration that is a multiple of `checkpoint_every`, with a seed derived from (seed, iteration);
so a run killed at any point and resumed from its last periodic checkpoint repeats exactly what
the uninterrupted run did. (Episodes running at such a reset are cut short: their last rollout
step is bootstrapped as usual and they are not counted in the episode statistics.)
"""

import csv
import io
import math
import random
import time
from collections import defaultdict, deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from pydrake.common.yaml import yaml_dump_typed
from tqdm import tqdm

from drake_dex.io import atomic_write
from drake_dex.learning.batched_env import BatchedEnv, ConcatenatedWorkers
from drake_dex.learning.checkpoints import (
    TrainingProgress,
    load_checkpoint,
    load_export_weights,
    save_checkpoint,
)
from drake_dex.learning.networks import DEFAULT_HIDDEN_SIZES, Actor, TwoHeadCritic
from drake_dex.learning.rollout import RolloutCollector, RolloutInfo, Teacher

__all__ = [
    "PPOConfig",
    "RolloutInfo",
    "TrainCallback",
    "TrainResult",
    "compute_gae",
    "kl_adaptive_learning_rate",
    "train",
]

CHECKPOINT_NAME = "checkpoint.pt"
PROGRESS_NAME = "progress.csv"


@dataclass
class PPOConfig:
    """PPO hyper-parameters; defaults follow REFERENCE section 4 where it gives a value."""

    seed: int = 0
    """Seeds the networks, the policy noise, minibatch order and env resets."""
    num_iterations: int = 1000
    """Total PPO iterations (a resumed run continues up to this number)."""
    rollout_steps: int = 32
    """T, steps per env per rollout (ECRL's rollout length)."""
    num_epochs: int = 4
    """Passes over each rollout (ECRL's data reuse k)."""
    minibatch_size: int = 32768
    """Transitions per gradient step; must divide rollout_steps x num_envs."""
    gamma_dense: float = 0.99
    """Discount of the dense reward."""
    gae_lambda_dense: float = 0.95
    """GAE lambda of the dense reward."""
    gamma_sparse: float = 0.99
    """Discount of the sparse reward (the scored v_sparse is this discount's value)."""
    gae_lambda_sparse: float = 0.95
    """GAE lambda of the sparse reward."""
    sparse_weight: float = 1.0
    """Weight of the sparse advantage in the policy advantage."""
    clip_coef: float = 0.2
    """PPO ratio clip; also the value clip when clip_value_loss is set."""
    clip_value_loss: bool = False
    """Clip value updates to +-clip_coef around the rollout values (CleanRL's clip_vloss). Off by
    default: returns are not normalised here, and a 0.2 clip would slow large-return heads."""
    value_coef: float = 0.5
    """Weight of (v_dense_loss + v_sparse_loss)."""
    entropy_coef: float = 1e-3
    """Weight of the entropy bonus."""
    bounds_loss_coef: float = 1e-4
    """Weight of the squared excess of action means beyond +-action_bound (rl_games' value)."""
    imitation_coef: float = 0.0
    """Weight of the imitation loss: sum over action dims of (mean - teacher action)^2, on the
    rollout's states. Above 0 it needs a teacher in the workers (see the module docstring)."""
    imitation_replay_rollouts: int = 1
    """Rollouts whose (policy_obs, teacher action) pairs the imitation term draws from."""
    learning_rate: float = 5e-4
    """Initial Adam learning rate; adapted to the KL afterwards."""
    min_learning_rate: float = 1e-6
    """Lower clamp of the adapted learning rate."""
    max_learning_rate: float = 1e-2
    """Upper clamp of the adapted learning rate."""
    kl_threshold: float = 0.016
    """After each epoch: lr / 1.5 if approx_kl > 2 x this, lr x 1.5 if approx_kl < this / 2."""
    weight_decay: float = 1e-5
    """Adam (L2) weight decay."""
    max_grad_norm: float = 1.0
    """Global gradient-norm clip over actor and critic."""
    actor_hidden_sizes: list[int] = field(default_factory=lambda: list(DEFAULT_HIDDEN_SIZES))
    """D2RL hidden widths of the actor."""
    critic_hidden_sizes: list[int] = field(default_factory=lambda: list(DEFAULT_HIDDEN_SIZES))
    """D2RL hidden widths of the critic."""
    init_log_std: float = 0.0
    """Initial log standard deviation of the policy."""
    noise_correlation: float = 0.0
    """Lag-1 correlation c of each env's exploration noise over policy steps (see
    `correlated_noise`); 0 is CleanRL's independent noise. Joint-target deltas with
    independent noise random-walk, whereas turning an object in the grasp takes a motion
    sustained over a second or so."""
    action_bound: float = 1.0
    """Actions are clipped to [-action_bound, action_bound] before the env sees them."""
    obs_clip: float = 5.0
    """Normalised observations are clipped to +-obs_clip."""
    torch_num_threads: int = 1
    """torch intra-op threads; fixed because results can depend on it."""
    checkpoint_every: int = 50
    """Iterations between checkpoints (and env resets; see the module docstring)."""
    tensorboard: bool = True
    """Also write TensorBoard events, if the tensorboard package is installed."""

    def validate(self) -> None:
        """Raises ValueError naming the first field with an invalid value."""
        checks = [
            ("num_iterations", self.num_iterations >= 1, "at least 1"),
            ("rollout_steps", self.rollout_steps >= 1, "at least 1"),
            ("num_epochs", self.num_epochs >= 1, "at least 1"),
            ("minibatch_size", self.minibatch_size >= 1, "at least 1"),
            ("gamma_dense", 0 < self.gamma_dense <= 1, "in (0, 1]"),
            ("gamma_sparse", 0 < self.gamma_sparse <= 1, "in (0, 1]"),
            ("gae_lambda_dense", 0 <= self.gae_lambda_dense <= 1, "in [0, 1]"),
            ("gae_lambda_sparse", 0 <= self.gae_lambda_sparse <= 1, "in [0, 1]"),
            ("sparse_weight", self.sparse_weight >= 0, "non-negative"),
            ("clip_coef", self.clip_coef > 0, "positive"),
            ("value_coef", self.value_coef >= 0, "non-negative"),
            ("entropy_coef", self.entropy_coef >= 0, "non-negative"),
            ("noise_correlation", 0 <= self.noise_correlation < 1, "in [0, 1)"),
            ("bounds_loss_coef", self.bounds_loss_coef >= 0, "non-negative"),
            ("imitation_coef", self.imitation_coef >= 0, "non-negative"),
            ("imitation_replay_rollouts", self.imitation_replay_rollouts >= 1, "at least 1"),
            ("learning_rate", self.learning_rate > 0, "positive"),
            ("min_learning_rate", 0 < self.min_learning_rate <= self.learning_rate,
             "positive and at most learning_rate"),
            ("max_learning_rate", self.max_learning_rate >= self.learning_rate,
             "at least learning_rate"),
            ("kl_threshold", self.kl_threshold > 0, "positive"),
            ("weight_decay", self.weight_decay >= 0, "non-negative"),
            ("max_grad_norm", self.max_grad_norm > 0, "positive"),
            ("actor_hidden_sizes", len(self.actor_hidden_sizes) > 0
             and min(self.actor_hidden_sizes) >= 1, "non-empty and positive"),
            ("critic_hidden_sizes", len(self.critic_hidden_sizes) > 0
             and min(self.critic_hidden_sizes) >= 1, "non-empty and positive"),
            ("action_bound", self.action_bound > 0, "positive"),
            ("obs_clip", self.obs_clip > 0, "positive"),
            ("torch_num_threads", self.torch_num_threads >= 1, "at least 1"),
            ("checkpoint_every", self.checkpoint_every >= 1, "at least 1"),
        ]  # fmt: skip
        for name, valid, requirement in checks:
            if not valid:
                raise ValueError(
                    f"PPOConfig.{name} must be {requirement}; got {getattr(self, name)!r}"
                )


class ImitationReplay:
    """The (policy_obs, teacher action) pairs of the last `capacity` rollouts, from which the
    imitation term draws its minibatches; saved in the checkpoint, so a resumed run repeats."""

    def __init__(self, capacity: int) -> None:
        self._rollouts: deque[tuple[torch.Tensor, torch.Tensor]] = deque(maxlen=capacity)
        self._obs = self._actions = torch.zeros(0)

    def add(self, policy_obs: torch.Tensor, teacher_actions: torch.Tensor) -> None:
        """Appends one rollout's (B, P) observations and (B, A) teacher actions; rows the
        teacher left unlabelled (NaN) are left out."""
        labelled = torch.isfinite(teacher_actions).all(dim=-1)
        self._rollouts.append((policy_obs[labelled], teacher_actions[labelled]))
        self._obs = torch.cat([obs for obs, _ in self._rollouts])
        self._actions = torch.cat([actions for _, actions in self._rollouts])

    def sample(self, size: int, generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
        """`size` pairs drawn uniformly, with replacement."""
        index = torch.randint(len(self._obs), (size,), generator=generator)
        return self._obs[index], self._actions[index]

    def state_dict(self) -> dict[str, Any]:
        return {"rollouts": [list(pair) for pair in self._rollouts]}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self._rollouts.clear()
        for obs, actions in state.get("rollouts", []):
            self.add(obs, actions)


class TrainCallback:
    """Hook into `train` between rollout and update (e.g. to train the ECRL pose estimator).

    Subclass and override what you need. For an exactly resumable run, also override
    `state_dict` / `load_state_dict` so the callback's own state (estimator weights, its
    optimiser, its random generator) is saved in the checkpoint.
    """

    def on_rollout_end(self, rollout: RolloutInfo, iteration: int) -> dict[str, float]:
        """Called after each rollout, before the PPO update.

        Args:
            rollout: The rollout just collected (do not modify it).
            iteration: The 0-based index of the running iteration.

        Returns:
            Scalars to log in this iteration's progress row, with namespaced names
            ("estimator/position_error"); the same names every iteration.
        """
        return {}

    def state_dict(self) -> dict[str, Any]:
        """State to store in the checkpoint (tensors and plain python values only)."""
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restores what `state_dict` returned."""


@dataclass
class TrainResult:
    """What `train` returns."""

    actor: Actor
    critic: TwoHeadCritic
    iteration: int
    """Completed iterations."""
    env_steps: int
    """Environment transitions collected (over all `train` calls of this run)."""


def compute_gae(
    rewards: np.ndarray,
    values: np.ndarray,
    dones: np.ndarray,
    last_values: np.ndarray,
    done_values: np.ndarray,
    gamma: float,
    gae_lambda: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Generalised advantage estimation for one reward and its value head.

    With auto-reset, the observation after a done step belongs to a new episode, so its value
    is replaced by `done_values[t]`: the value of the ended episode's final state for a
    bootstrapped truncation, 0 for a termination.

        next_t  = done_values[t] if dones[t] else (values[t + 1], or last_values at t = T - 1)
        delta_t = rewards[t] + gamma * next_t - values[t]
        adv_t   = delta_t + gamma * gae_lambda * (1 - dones[t]) * adv_{t + 1}

    Args:
        rewards: (T, N) reward of each transition.
        values: (T, N) value of the observation each action was taken in.
        dones: (T, N) bool, the episode ended with this transition.
        last_values: (N,) value of the observation after the last step.
        done_values: (T, N) value standing in for the next observation where done.
        gamma: Discount.
        gae_lambda: GAE lambda.

    Returns:
        (advantages, returns), each (T, N) float32; returns = advantages + values.
    """
    num_steps = rewards.shape[0]
    advantages = np.zeros_like(values, dtype=np.float32)
    next_advantage = np.zeros_like(last_values, dtype=np.float32)
    for t in reversed(range(num_steps)):
        following_values = last_values if t == num_steps - 1 else values[t + 1]
        not_done = 1.0 - dones[t].astype(np.float32)
        next_values = not_done * following_values + (1.0 - not_done) * done_values[t]
        delta = rewards[t] + gamma * next_values - values[t]
        next_advantage = delta + gamma * gae_lambda * not_done * next_advantage
        advantages[t] = next_advantage
    return advantages, advantages + values


def kl_adaptive_learning_rate(learning_rate: float, approx_kl: float, config: PPOConfig) -> float:
    """Divides the rate by 1.5 if approx_kl > 2 thr, multiplies by 1.5 if < thr / 2, clamps it.

    Args:
        learning_rate: The current rate.
        approx_kl: Mean approximate KL of the last epoch.
        config: Supplies kl_threshold (thr) and the clamp.

    Returns:
        The new rate.
    """
    if approx_kl > 2.0 * config.kl_threshold:
        learning_rate /= 1.5
    elif approx_kl < 0.5 * config.kl_threshold:
        learning_rate *= 1.5
    return min(max(learning_rate, config.min_learning_rate), config.max_learning_rate)


def _value_loss(
    values: torch.Tensor,
    rollout_values: torch.Tensor,
    returns: torch.Tensor,
    clip_coef: float,
    clip_value_loss: bool,
) -> torch.Tensor:
    """0.5 x mean squared error to the returns, optionally clipped like CleanRL's clip_vloss."""
    unclipped = (values - returns) ** 2
    if not clip_value_loss:
        return 0.5 * unclipped.mean()
    clipped_values = rollout_values + (values - rollout_values).clamp(-clip_coef, clip_coef)
    return 0.5 * torch.max(unclipped, (clipped_values - returns) ** 2).mean()


def _explained_variance(predicted: np.ndarray, target: np.ndarray) -> float:
    """1 - Var(target - predicted) / Var(target); NaN where the target is constant."""
    target_variance = np.var(target)
    if target_variance == 0:
        return math.nan
    return float(1.0 - np.var(target - predicted) / target_variance)


def _mean_or_nan(values: Sequence[float]) -> float:
    return float(np.mean(values)) if len(values) > 0 else math.nan


# Rollout noise seeds derive from (seed, iteration, ROLLOUT_STREAM); env resets from
# (seed, iteration).
ROLLOUT_STREAM = 1


def _iteration_seed(seed: int, iteration: int, *stream: int) -> int:
    return int(np.random.SeedSequence([seed, iteration, *stream]).generate_state(1)[0])


class _ProgressLog:
    """progress.csv (one row per iteration) and, if available, TensorBoard."""

    def __init__(
        self, run_dir: Path, resume_iteration: int, env_steps: int, use_tensorboard: bool
    ) -> None:
        """Opens the log, dropping rows of iterations a resumed run is about to repeat."""
        self.path = run_dir / PROGRESS_NAME
        self.fieldnames: list[str] = []
        if self.path.exists():
            rows = self._read_rows()
            self._rewrite([row for row in rows if int(row["iteration"]) < resume_iteration])
        self.tensorboard = None
        if use_tensorboard:
            try:
                from torch.utils.tensorboard import SummaryWriter
            except ImportError:
                pass  # TensorBoard is optional; the CSV is the record.
            else:
                # purge_step drops events a resumed run is about to repeat.
                self.tensorboard = SummaryWriter(run_dir / "tensorboard", purge_step=env_steps)

    def write(self, row: dict[str, float], env_steps: int) -> None:
        """Appends a row; a column seen for the first time rewrites the file with it."""
        new_columns = [key for key in row if key not in self.fieldnames]
        if new_columns:
            rows = self._read_rows() if self.fieldnames else []
            self.fieldnames += new_columns
            self._rewrite(rows)
        with open(self.path, "a", newline="") as file:
            csv.DictWriter(file, self.fieldnames).writerow(row)
        if self.tensorboard is not None:
            for key, value in row.items():
                self.tensorboard.add_scalar(key, value, global_step=env_steps)

    def close(self) -> None:
        if self.tensorboard is not None:
            self.tensorboard.close()

    def _read_rows(self) -> list[dict[str, str]]:
        with open(self.path, newline="") as file:
            reader = csv.DictReader(file)
            rows = list(reader)
            self.fieldnames = list(reader.fieldnames or [])
        return rows

    def _rewrite(self, rows: list[dict[str, str]]) -> None:
        text = io.StringIO()
        writer = csv.DictWriter(text, self.fieldnames)
        writer.writeheader()
        writer.writerows(rows)
        atomic_write(self.path, lambda file: file.write(text.getvalue()))


def train(
    config: PPOConfig,
    env: BatchedEnv,
    run_dir: Path,
    *,
    callbacks: Sequence[TrainCallback] = (),
    progress_bar: bool = True,
    teacher: Teacher | None = None,
    teacher_drives: bool = False,
    init_export: Path | None = None,
) -> TrainResult:
    """Trains actor and critic with PPO on `env`, resuming from `run_dir/checkpoint.pt` if any.

    Sets torch's thread count and deterministic mode and seeds python's, numpy's and torch's
    global generators (for code outside this module); this module draws only from its own
    seeded torch generators.

    Args:
        config: Hyper-parameters (validated here).
        env: The environments; never closed here.
        run_dir: Output directory (created if missing).
        callbacks: Hooks called after each rollout; their scalars are logged.
        progress_bar: Show a tqdm bar with steps/s and success rate.
        teacher: Labels for the imitation term, for an env stepped in this process (workers
            build their own: see `drake_dex.learning.rollout.make_collector`).
        teacher_drives: The envs the teacher labels act on its action (see the module
            docstring); for an env stepped in this process, like `teacher`.
        init_export: An agent export (`agent.pt`) whose actor and critic start a new run;
            counters, optimiser and learning rate start fresh. Unused when resuming.

    Returns:
        The trained modules and counters.

    Raises:
        ValueError: An invalid config, a minibatch size that does not divide the batch, or a
            checkpoint built for other observation/action sizes; the message names the value.
    """
    config.validate()
    num_envs, num_steps = env.num_envs, config.rollout_steps
    policy_obs_dim, critic_obs_dim, action_dim = (
        env.policy_obs_dim,
        env.critic_obs_dim,
        env.action_dim,
    )
    batch_size = num_envs * num_steps
    if batch_size % config.minibatch_size != 0:
        raise ValueError(
            f"PPOConfig.minibatch_size={config.minibatch_size} does not divide the batch "
            f"rollout_steps x num_envs = {num_steps} x {num_envs} = {batch_size}"
        )
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)

    torch.set_num_threads(config.torch_num_threads)
    torch.use_deterministic_algorithms(True)
    random.seed(config.seed)
    np.random.seed(config.seed)
    torch.manual_seed(config.seed)
    generator = torch.Generator().manual_seed(config.seed)

    actor = Actor(
        policy_obs_dim,
        action_dim,
        config.actor_hidden_sizes,
        action_bound=config.action_bound,
        init_log_std=config.init_log_std,
        obs_clip=config.obs_clip,
        generator=generator,
    )
    critic = TwoHeadCritic(
        critic_obs_dim, config.critic_hidden_sizes, obs_clip=config.obs_clip, generator=generator
    )
    parameters = [*actor.parameters(), *critic.parameters()]
    optimizer = torch.optim.Adam(
        parameters, lr=config.learning_rate, eps=1e-5, weight_decay=config.weight_decay
    )
    checkpoint_path = run_dir / CHECKPOINT_NAME
    imitation_replay = ImitationReplay(config.imitation_replay_rollouts)
    if checkpoint_path.exists():
        progress = load_checkpoint(
            checkpoint_path,
            actor=actor,
            critic=critic,
            optimizer=optimizer,
            torch_generator=generator,
        )
        if len(progress.callback_states) != len(callbacks):
            raise ValueError(
                f"{checkpoint_path} holds {len(progress.callback_states)} callback states; "
                f"{len(callbacks)} callbacks were given"
            )
        for callback, state in zip(callbacks, progress.callback_states, strict=True):
            callback.load_state_dict(state)
        imitation_replay.load_state_dict(progress.imitation_replay)
    else:
        if init_export is not None:
            load_export_weights(init_export, actor=actor, critic=critic)
        progress = TrainingProgress(config.learning_rate, 0, 0, [])
    learning_rate, env_steps = progress.learning_rate, progress.env_steps
    config_yaml = yaml_dump_typed(config)
    atomic_write(run_dir / "config.yaml", lambda file: file.write(config_yaml))
    log = _ProgressLog(run_dir, progress.iteration, env_steps, config.tensorboard)
    bar = tqdm(
        total=config.num_iterations,
        initial=progress.iteration,
        disable=not progress_bar,
        unit="iter",
        dynamic_ncols=True,
    )

    if isinstance(env, ConcatenatedWorkers):
        if teacher is not None or teacher_drives:
            raise ValueError(
                "teacher= and teacher_drives= are for an in-process env; workers build their own"
            )
        collector = env
    else:
        collector = RolloutCollector(env, teacher, teacher_drives)
    episode_return = np.zeros(num_envs)
    episode_length = np.zeros(num_envs, dtype=np.int64)
    first_iteration = completed = progress.iteration
    for iteration in range(first_iteration, config.num_iterations):
        iteration_start = time.perf_counter()
        if iteration == first_iteration or iteration % config.checkpoint_every == 0:
            collector.reset(seed=_iteration_seed(config.seed, iteration))
            episode_return[:] = 0.0
            episode_length[:] = 0

        # ---- Rollout: T steps of N envs, the actions sampled where the envs run. ----
        rollout = collector.collect(
            actor,
            num_steps,
            seed=_iteration_seed(config.seed, iteration, ROLLOUT_STREAM),
            noise_correlation=config.noise_correlation,
            action_bound=config.action_bound,
        )
        env_steps += batch_size
        has_teacher = rollout.teacher_actions.shape[-1] == action_dim
        if config.imitation_coef > 0 and not has_teacher:
            raise ValueError(
                f"PPOConfig.imitation_coef={config.imitation_coef} needs teacher actions, and "
                "the rollout has none: the env workers were built without a teacher"
            )
        dones = rollout.terminated | rollout.truncated
        student = ~rollout.driven  # (T, N): the steps PPO learns from
        if not student.any():
            raise ValueError(
                "the teacher drove every env step of the rollout: PPO has no student steps "
                "(let the teacher label, and so drive, fewer copies)"
            )
        with torch.no_grad():
            values = critic(torch.from_numpy(rollout.critic_obs.reshape(batch_size, -1)))
            v_dense, v_sparse = (v.numpy().reshape(num_steps, num_envs) for v in values)
            last_v_dense, last_v_sparse = critic(torch.from_numpy(rollout.last_critic_obs))
            # Value of the ended episode's final state, standing in for the next obs where
            # truncated (0 where terminated).
            done_v_dense = np.zeros((num_steps, num_envs), dtype=np.float32)
            done_v_sparse = np.zeros((num_steps, num_envs), dtype=np.float32)
            if "final_critic_obs" in rollout.info and rollout.truncated.any():
                final_obs = np.asarray(rollout.info["final_critic_obs"], dtype=np.float32)
                final_dense, final_sparse = critic(torch.from_numpy(final_obs[rollout.truncated]))
                done_v_dense[rollout.truncated] = final_dense.numpy()
                done_v_sparse[rollout.truncated] = final_sparse.numpy()

        finished_returns: list[float] = []
        finished_lengths: list[int] = []
        for t in range(num_steps):
            episode_return += rollout.reward_dense[t] + rollout.reward_sparse[t]
            episode_length += 1
            finished_returns += episode_return[dones[t] & student[t]].tolist()
            finished_lengths += episode_length[dones[t] & student[t]].tolist()
            episode_return[dones[t]] = 0.0
            episode_length[dones[t]] = 0
        successes, evaluated_attempts = 0.0, 0
        teacher_successes, teacher_attempts = 0.0, 0
        if "success" in rollout.info:
            evaluated = np.asarray(rollout.info.get("success_evaluated", dones), dtype=bool)
            successes = float(np.sum(rollout.info["success"][evaluated & student]))
            evaluated_attempts = int((evaluated & student).sum())
            teacher_successes = float(np.sum(rollout.info["success"][evaluated & ~student]))
            teacher_attempts = int((evaluated & ~student).sum())

        callback_scalars: dict[str, float] = {}
        for callback in callbacks:
            callback_scalars.update(callback.on_rollout_end(rollout, iteration))

        # ---- Advantages: one GAE per reward, each against its own value head. ----
        adv_dense, returns_dense = compute_gae(
            rollout.reward_dense,
            v_dense,
            dones,
            last_v_dense.numpy(),
            done_v_dense,
            gamma=config.gamma_dense,
            gae_lambda=config.gae_lambda_dense,
        )
        adv_sparse, returns_sparse = compute_gae(
            rollout.reward_sparse,
            v_sparse,
            dones,
            last_v_sparse.numpy(),
            done_v_sparse,
            gamma=config.gamma_sparse,
            gae_lambda=config.gae_lambda_sparse,
        )
        policy_advantages = adv_dense + config.sparse_weight * adv_sparse
        policy_advantages = (policy_advantages - policy_advantages[student].mean()) / (
            policy_advantages[student].std() + 1e-8
        )

        # ---- PPO update: num_epochs passes of minibatches over the flattened rollout. ----
        b_policy_obs = torch.from_numpy(rollout.policy_obs.reshape(batch_size, policy_obs_dim))
        b_critic_obs = torch.from_numpy(rollout.critic_obs.reshape(batch_size, critic_obs_dim))
        b_actions = torch.from_numpy(rollout.sampled_actions.reshape(batch_size, action_dim))
        b_log_probs = torch.from_numpy(rollout.log_probs.reshape(-1))
        b_advantages = torch.from_numpy(policy_advantages.reshape(-1))
        b_v_dense = torch.from_numpy(v_dense.reshape(-1))
        b_v_sparse = torch.from_numpy(v_sparse.reshape(-1))
        b_returns_dense = torch.from_numpy(returns_dense.reshape(-1))
        b_returns_sparse = torch.from_numpy(returns_sparse.reshape(-1))
        if has_teacher:
            imitation_replay.add(
                b_policy_obs, torch.from_numpy(rollout.teacher_actions.reshape(batch_size, -1))
            )
        student_rows = torch.from_numpy(np.flatnonzero(student.reshape(-1)))
        stats: dict[str, list[float]] = defaultdict(list)
        for _ in range(config.num_epochs):
            permutation = student_rows[torch.randperm(len(student_rows), generator=generator)]
            epoch_kls = []
            for start in range(0, len(student_rows), config.minibatch_size):
                index = permutation[start : start + config.minibatch_size]
                distribution = actor(b_policy_obs[index])
                new_log_probs = distribution.log_prob(b_actions[index]).sum(dim=-1)
                entropy = distribution.entropy().sum(dim=-1).mean()
                log_ratio = new_log_probs - b_log_probs[index]
                ratio = log_ratio.exp()
                with torch.no_grad():
                    approx_kl = ((ratio - 1.0) - log_ratio).mean()  # Schulman's k3 estimator.
                    clipfrac = ((ratio - 1.0).abs() > config.clip_coef).float().mean()
                advantages = b_advantages[index]
                pg_loss = torch.max(
                    -advantages * ratio,
                    -advantages * ratio.clamp(1.0 - config.clip_coef, 1.0 + config.clip_coef),
                ).mean()
                new_v_dense, new_v_sparse = critic(b_critic_obs[index])
                v_dense_loss = _value_loss(
                    new_v_dense,
                    b_v_dense[index],
                    b_returns_dense[index],
                    config.clip_coef,
                    config.clip_value_loss,
                )
                v_sparse_loss = _value_loss(
                    new_v_sparse,
                    b_v_sparse[index],
                    b_returns_sparse[index],
                    config.clip_coef,
                    config.clip_value_loss,
                )
                bounds_loss = actor.bounds_loss(distribution.mean).mean()
                imitation_loss = torch.zeros(())
                if has_teacher:
                    replay_obs, teacher_actions = imitation_replay.sample(len(index), generator)
                    replay_means = actor(replay_obs).mean
                    imitation_loss = (replay_means - teacher_actions).square().sum(dim=-1).mean()
                loss = (
                    pg_loss
                    - config.entropy_coef * entropy
                    + config.value_coef * (v_dense_loss + v_sparse_loss)
                    + config.bounds_loss_coef * bounds_loss
                    + config.imitation_coef * imitation_loss
                )
                if not torch.isfinite(loss):
                    raise FloatingPointError(
                        f"iteration {iteration}: non-finite loss {loss.item()} (pg_loss "
                        f"{pg_loss.item()}, v_dense_loss {v_dense_loss.item()}, v_sparse_loss "
                        f"{v_sparse_loss.item()}, entropy {entropy.item()})"
                    )
                optimizer.zero_grad()
                loss.backward()
                grad_norm = torch.nn.utils.clip_grad_norm_(parameters, config.max_grad_norm)
                optimizer.step()
                minibatch_stats = {
                    "pg_loss": pg_loss,
                    "v_dense_loss": v_dense_loss,
                    "v_sparse_loss": v_sparse_loss,
                    "entropy": entropy,
                    "bounds_loss": bounds_loss,
                    **({"imitation_loss": imitation_loss} if has_teacher else {}),
                    "approx_kl": approx_kl,
                    "clipfrac": clipfrac,
                    "grad_norm": grad_norm,
                }
                for name, value in minibatch_stats.items():
                    stats[name].append(value.item())
                epoch_kls.append(approx_kl.item())
            learning_rate = kl_adaptive_learning_rate(
                learning_rate, float(np.mean(epoch_kls)), config
            )
            for group in optimizer.param_groups:
                group["lr"] = learning_rate

        # ---- Normaliser statistics, after the update that used the previous ones. ----
        actor.obs_normalizer.update(b_policy_obs)
        critic.obs_normalizer.update(b_critic_obs)

        # ---- Logging: one row per iteration. ----
        steps_per_s = batch_size / (time.perf_counter() - iteration_start)
        success_rate = successes / evaluated_attempts if evaluated_attempts else math.nan
        teacher_success_rate = (
            teacher_successes / teacher_attempts if teacher_attempts else math.nan
        )
        row: dict[str, float] = {
            "iteration": iteration,
            "charts/env_steps": env_steps,
            "charts/learning_rate": learning_rate,
            "charts/steps_per_s": steps_per_s,
            "charts/success_rate": success_rate,
            "charts/teacher_success_rate": teacher_success_rate,
            "charts/episode_return": _mean_or_nan(finished_returns),
            "charts/episode_length": _mean_or_nan(finished_lengths),
            "charts/episodes": len(finished_returns),
            "charts/reward_dense": float(rollout.reward_dense[student].mean()),
            "charts/reward_sparse": float(rollout.reward_sparse[student].mean()),
            "charts/action_std": float(actor.log_std.detach().exp().mean()),
            "losses/explained_variance_dense": _explained_variance(
                v_dense[student], returns_dense[student]
            ),
            "losses/explained_variance_sparse": _explained_variance(
                v_sparse[student], returns_sparse[student]
            ),
        }
        row.update({f"losses/{name}": float(np.mean(values)) for name, values in stats.items()})
        for key, values in rollout.info.items():
            if values.ndim == 2 and values.dtype.kind in "biuf":
                row[key if "/" in key else f"info/{key}"] = _mean_or_nan(
                    values[student & np.isfinite(values)]
                )
        for key, value in callback_scalars.items():
            if key in row:
                raise ValueError(f"callback scalar {key!r} collides with a progress column")
            row[key] = float(value)
        log.write(row, env_steps)

        completed = iteration + 1
        if completed % config.checkpoint_every == 0 or completed == config.num_iterations:
            save_checkpoint(
                checkpoint_path,
                actor=actor,
                critic=critic,
                optimizer=optimizer,
                progress=TrainingProgress(
                    learning_rate=learning_rate,
                    iteration=completed,
                    env_steps=env_steps,
                    callback_states=[callback.state_dict() for callback in callbacks],
                    imitation_replay=imitation_replay.state_dict(),
                ),
                torch_generator=generator,
                config=config,
            )
        bar.update(1)
        bar.set_postfix(steps_per_s=f"{steps_per_s:.0f}", success=f"{success_rate:.2f}")
    bar.close()
    log.close()
    return TrainResult(actor=actor, critic=critic, iteration=completed, env_steps=env_steps)
