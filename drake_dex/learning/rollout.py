"""Rollouts: T steps of a `BatchedEnv` with actions sampled from the Gaussian policy.

`RolloutCollector` holds one env's rollout state (its current observation and exploration
noise) and runs the sampling loop. The trainer uses one around an in-process env; a
`SubprocessBatchedEnv` or `RayBatchedEnv` holds one in each worker and runs the loop there,
with a copy of the actor (`collect`): one message per worker and rollout instead of one per
step, so a worker never waits for the trainer's inference or for the slowest worker. On this
2-core machine that is 1.4x the policy steps per second of stepping in lockstep.

Each collector draws its noise from a torch generator seeded by the `seed` of the call (the
workers' seeds derive from it as their reset seeds do), so a rollout depends only on the
actor, the env state and that seed.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from typing import Any, NamedTuple

import numpy as np
import torch

from drake_dex.learning.batched_env import BatchedEnv, StepBatch
from drake_dex.learning.networks import Actor

__all__ = ["RolloutCollector", "RolloutInfo", "Teacher", "correlated_noise", "make_collector"]

Teacher = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""`teacher(policy_obs, student_actions) -> actions` (N, A) for the env's current state; it
may read the true state of the env it was built for (a privileged teacher whose actions the
student imitates). `student_actions` (N, A) is what the student would do there, its Gaussian's
mean clipped to the action bound: a teacher may label a correction to it."""


@dataclass
class RolloutInfo:
    """One rollout as numpy arrays, T steps x N envs (what `TrainCallback`s receive).

    Step t is: the env was in `policy_obs[t]` / `critic_obs[t]`, received `actions[t]` and
    returned the rewards, done flags and `info[key][t]` of that transition (with auto-reset,
    `policy_obs[t + 1]` is a new episode's first observation where `terminated[t] | truncated[t]`).
    """

    policy_obs: np.ndarray
    """(T, N, P) float32."""
    critic_obs: np.ndarray
    """(T, N, C) float32."""
    actions: np.ndarray
    """(T, N, A) float32: the clipped actions the env received."""
    sampled_actions: np.ndarray
    """(T, N, A) float32: the unclipped samples (PPO's ratios are theirs)."""
    log_probs: np.ndarray
    """(T, N) float32: log-probability of each sample under the rollout's policy."""
    reward_dense: np.ndarray
    """(T, N) float32."""
    reward_sparse: np.ndarray
    """(T, N) float32."""
    terminated: np.ndarray
    """(T, N) bool."""
    truncated: np.ndarray
    """(T, N) bool."""
    info: dict[str, np.ndarray]
    """Every info array of `env.step`, stacked: (T, N, ...)."""
    last_critic_obs: np.ndarray
    """(N, C) float32: the critic observation after the last step (to bootstrap from)."""
    teacher_actions: np.ndarray
    """(T, N, A) float32: the teacher's action in the state of step t (DAgger labels: the
    student acts, the teacher says what it would have done), or (T, N, 0) without a teacher."""
    driven: np.ndarray
    """(T, N) bool: the env received the teacher's action, not the student's sample (with
    `teacher_drives`, on the copies the teacher labels); PPO leaves these steps out."""

    @staticmethod
    def concatenate(rollouts: Sequence[RolloutInfo]) -> RolloutInfo:
        """Rollouts of disjoint envs (the workers', in order) side by side: N is summed."""
        joined = {}
        for f in fields(RolloutInfo):
            values = [getattr(r, f.name) for r in rollouts]
            if f.name == "info":
                joined[f.name] = {k: np.concatenate([v[k] for v in values], 1) for k in values[0]}
            else:
                joined[f.name] = np.concatenate(values, 0 if f.name == "last_critic_obs" else 1)
        return RolloutInfo(**joined)


def correlated_noise(
    previous: torch.Tensor | None, fresh: torch.Tensor, correlation: float, restart: np.ndarray
) -> torch.Tensor:
    """AR(1) exploration noise: c * previous + sqrt(1 - c^2) * fresh, and `fresh` where there
    is no previous noise or `restart` (N,) marks an env whose episode just ended.

    Each element stays N(0, 1) marginally, so the action is still a sample of the Gaussian
    policy N(mean, std) and PPO's log-probabilities and ratios are unchanged; only successive
    actions of an env are correlated (correlation time about 1 / (1 - c) steps).
    """
    if previous is None or correlation == 0.0:
        return fresh
    restart = torch.from_numpy(np.asarray(restart, dtype=bool))[:, None]
    return torch.where(
        restart, fresh, correlation * previous + np.sqrt(1.0 - correlation**2) * fresh
    )


class _Step(NamedTuple):
    """One rollout step: the batch acted in, the batch returned, and the action."""

    before: StepBatch
    after: StepBatch
    sample: np.ndarray
    clipped: np.ndarray
    log_prob: np.ndarray
    teacher_action: np.ndarray
    driven: np.ndarray


class RolloutCollector:
    """Steps one `BatchedEnv` with actions sampled from an actor, keeping the observation
    and the exploration noise between rollouts (until the next `reset`).

    With `teacher_drives`, the copies the teacher labels (finite rows of its action) act on
    the teacher's action, clipped like the student's: their labels then come from the
    teacher's own trajectory, whose past actions the student sees in the joint targets.
    """

    def __init__(
        self, env: BatchedEnv, teacher: Teacher | None = None, teacher_drives: bool = False
    ) -> None:
        if teacher_drives and teacher is None:
            raise ValueError("teacher_drives=True needs a teacher")
        self.env = env
        self.teacher = teacher
        self.teacher_drives = teacher_drives
        self._batch: StepBatch | None = None
        self._noise: torch.Tensor | None = None
        self._restart = np.zeros(env.num_envs, dtype=bool)

    def reset(self, seed: int) -> StepBatch:
        """Resets the env (`env.reset(seed)`) and the exploration noise."""
        self._batch = self._checked(self.env.reset(seed))
        self._noise, self._restart = None, np.zeros(self.env.num_envs, dtype=bool)
        return self._batch

    def step(self, actions: np.ndarray) -> StepBatch:
        """One `env.step`; the next rollout continues from its observation."""
        self._batch = self._checked(self.env.step(actions))
        self._restart = self._batch.terminated | self._batch.truncated
        return self._batch

    def collect(
        self,
        actor: Actor,
        num_steps: int,
        seed: int,
        noise_correlation: float = 0.0,
        action_bound: float = 1.0,
    ) -> RolloutInfo:
        """T = `num_steps` steps from the current observation.

        Actions are samples mean + std * noise of the actor's Gaussian (noise AR(1)-correlated
        over an env's steps with `noise_correlation`, see `correlated_noise`), clipped to
        +-action_bound before the env sees them; the log-probability is the unclipped
        sample's, as with gymnasium's ClipAction wrapper in CleanRL.
        """
        if num_steps < 1:
            raise ValueError(f"num_steps must be at least 1; got {num_steps}")
        if self._batch is None:
            raise RuntimeError("RolloutCollector.collect before reset")
        generator = torch.Generator().manual_seed(int(seed))
        steps: list[_Step] = []
        for t in range(num_steps):
            before = self._batch
            with torch.no_grad():
                distribution = actor(torch.from_numpy(np.asarray(before.policy_obs, np.float32)))
                fresh = torch.randn(distribution.mean.shape, generator=generator)
                self._noise = correlated_noise(self._noise, fresh, noise_correlation, self._restart)
                sample = distribution.mean + distribution.stddev * self._noise
                log_prob = distribution.log_prob(sample).sum(dim=-1).numpy()
            clipped = np.clip(sample.numpy(), -action_bound, action_bound)
            student_action = np.clip(distribution.mean.numpy(), -action_bound, action_bound)
            teacher_action = (
                np.zeros((self.env.num_envs, 0))
                if self.teacher is None
                else np.asarray(self.teacher(before.policy_obs, student_action))
            )
            driven = np.zeros(self.env.num_envs, dtype=bool)
            if self.teacher_drives:
                driven = np.isfinite(teacher_action).all(axis=-1)
                clipped[driven] = np.clip(teacher_action[driven], -action_bound, action_bound)
            after = self.step(clipped)
            if steps and set(after.info) != set(steps[0].after.info):
                raise ValueError(
                    f"env.step returned info keys {sorted(after.info)} at rollout step {t}; "
                    f"step 0 returned {sorted(steps[0].after.info)}"
                )
            steps.append(
                _Step(before, after, sample.numpy(), clipped, log_prob, teacher_action, driven)
            )

        def stacked(values, dtype=np.float32) -> np.ndarray:
            return np.stack(list(values)).astype(dtype)

        return RolloutInfo(
            policy_obs=stacked(s.before.policy_obs for s in steps),
            critic_obs=stacked(s.before.critic_obs for s in steps),
            actions=stacked(s.clipped for s in steps),
            sampled_actions=stacked(s.sample for s in steps),
            log_probs=stacked(s.log_prob for s in steps),
            reward_dense=stacked(s.after.reward_dense for s in steps),
            reward_sparse=stacked(s.after.reward_sparse for s in steps),
            terminated=stacked((s.after.terminated for s in steps), bool),
            truncated=stacked((s.after.truncated for s in steps), bool),
            info={k: np.stack([s.after.info[k] for s in steps]) for k in steps[0].after.info},
            last_critic_obs=np.asarray(self._batch.critic_obs, np.float32),
            teacher_actions=stacked(s.teacher_action for s in steps),
            driven=stacked((s.driven for s in steps), bool),
        )

    def _checked(self, batch: StepBatch) -> StepBatch:
        env = self.env
        batch.check(env.num_envs, env.policy_obs_dim, env.critic_obs_dim)
        return batch


def make_collector(env: BatchedEnv, env_factory: Any) -> RolloutCollector:
    """The collector a rollout worker runs around `env`, with the teacher of the factory that
    built it when the factory has one (`env_factory.make_teacher(env)`, which may return None),
    driving its copies when the factory's `teacher_drives` is set."""
    make_teacher = getattr(env_factory, "make_teacher", None)
    teacher = None if make_teacher is None else make_teacher(env)
    drives = teacher is not None and getattr(env_factory, "teacher_drives", False)
    return RolloutCollector(env, teacher, teacher_drives=drives)
