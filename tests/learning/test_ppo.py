"""PPO on a toy point-mass reach task, GAE by hand, checkpoints, resume and config errors."""

from __future__ import annotations

import csv
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import torch
from pydrake.common.yaml import yaml_load_typed

from drake_dex.learning.batched_env import StepBatch
from drake_dex.learning.checkpoints import (
    load_agent_export,
    load_checkpoint,
    save_agent_export,
)
from drake_dex.learning.networks import Actor, RunningObsNormalizer, TwoHeadCritic
from drake_dex.learning.ppo import (
    ImitationReplay,
    PPOConfig,
    RolloutInfo,
    TrainCallback,
    TrainResult,
    compute_gae,
    kl_adaptive_learning_rate,
    train,
)
from drake_dex.learning.rollout import RolloutCollector, Teacher


class PointReachEnv:
    """N point masses in the box [-1, 1]^2, each to reach its own goal within 40 steps.

    The action is a velocity command in [-1, 1]^2 moving the point by 0.1 per unit per step.
    Dense reward: 10 x the decrease of the distance to the goal (potential shaping). Sparse
    reward: 1 on reaching the goal (distance < 0.1), which terminates the episode; 40 steps
    without success truncate it. Policy obs: goal - position and position (4). Critic obs adds the
    fraction of the time limit used (5), which the truncation bootstrap needs.
    """

    max_steps = 40
    goal_radius = 0.1
    step_size = 0.1

    def __init__(self, num_envs: int, policy_obs_dim: int = 4) -> None:
        self.num_envs = num_envs
        # Padding with zeros lets a test build an env with another observation size.
        self.policy_obs_dim = policy_obs_dim
        self.critic_obs_dim = policy_obs_dim + 1
        self.action_dim = 2
        self._rng = np.random.default_rng(0)
        self._position = np.zeros((num_envs, 2))
        self._goal = np.zeros((num_envs, 2))
        self._steps = np.zeros(num_envs, dtype=np.int64)

    def _start_episodes(self, mask: np.ndarray) -> None:
        count = int(mask.sum())
        position = self._rng.uniform(-1, 1, (count, 2))
        goal = self._rng.uniform(-1, 1, (count, 2))
        # Goals at least 0.5 away, so that no episode is won at the start by chance.
        too_close = np.linalg.norm(goal - position, axis=1) < 0.5
        while too_close.any():
            goal[too_close] = self._rng.uniform(-1, 1, (int(too_close.sum()), 2))
            too_close = np.linalg.norm(goal - position, axis=1) < 0.5
        self._position[mask], self._goal[mask] = position, goal
        self._steps[mask] = 0

    def _observations(self) -> tuple[np.ndarray, np.ndarray]:
        padding = np.zeros((self.num_envs, self.policy_obs_dim - 4))
        policy_obs = np.concatenate([self._goal - self._position, self._position, padding], axis=1)
        time_fraction = (self._steps / self.max_steps)[:, None]
        critic_obs = np.concatenate([policy_obs, time_fraction], axis=1)
        return policy_obs.astype(np.float32), critic_obs.astype(np.float32)

    def reset(self, seed: int) -> StepBatch:
        self._rng = np.random.default_rng(seed)
        self._start_episodes(np.ones(self.num_envs, dtype=bool))
        policy_obs, critic_obs = self._observations()
        zeros = np.zeros(self.num_envs, dtype=np.float32)
        no = np.zeros(self.num_envs, dtype=bool)
        return StepBatch(policy_obs, critic_obs, zeros, zeros.copy(), no, no.copy())

    def step(self, actions: np.ndarray) -> StepBatch:
        distance_before = np.linalg.norm(self._goal - self._position, axis=1)
        self._position = np.clip(self._position + self.step_size * actions, -1, 1)
        self._steps += 1
        distance = np.linalg.norm(self._goal - self._position, axis=1)
        success = distance < self.goal_radius
        truncated = ~success & (self._steps >= self.max_steps)
        reward_dense = 10.0 * (distance_before - distance)
        reward_sparse = success.astype(np.float32)
        _, final_critic_obs = self._observations()
        self._start_episodes(success | truncated)
        policy_obs, critic_obs = self._observations()
        info = {
            "success": success,
            "final_critic_obs": final_critic_obs,
            "reward/progress": reward_dense,
            "reward/success": reward_sparse,
        }
        return StepBatch(
            policy_obs, critic_obs, reward_dense, reward_sparse, success, truncated, info
        )


def small_config(**overrides: object) -> PPOConfig:
    """A CPU-sized config: 16 envs x 32 steps = 512 transitions per iteration."""
    config = PPOConfig(
        seed=3,
        num_iterations=30,
        rollout_steps=32,
        num_epochs=8,
        minibatch_size=128,
        learning_rate=1e-3,
        max_learning_rate=3e-3,
        actor_hidden_sizes=[64, 64],
        critic_hidden_sizes=[64, 64],
        checkpoint_every=10,
        tensorboard=False,
    )
    for name, value in overrides.items():
        setattr(config, name, value)
    return config


def read_rows(run_dir: Path) -> list[dict[str, str]]:
    """progress.csv without the wall-clock column, which differs between identical runs."""
    with open(run_dir / "progress.csv", newline="") as file:
        rows = list(csv.DictReader(file))
    for row in rows:
        del row["charts/steps_per_s"]
    return rows


def evaluate(policy: Callable[[np.ndarray], np.ndarray]) -> tuple[float, float]:
    """Success rate and mean return of the episodes that end in 64 envs x 200 steps."""
    env = PointReachEnv(num_envs=64)
    batch = env.reset(seed=123)
    episode_return = np.zeros(64)
    successes, returns = [], []
    for _ in range(200):
        batch = env.step(np.clip(policy(batch.policy_obs), -1, 1))
        episode_return += batch.reward_dense + batch.reward_sparse
        done = batch.terminated | batch.truncated
        successes += batch.info["success"][done].tolist()
        returns += episode_return[done].tolist()
        episode_return[done] = 0
    return float(np.mean(successes)), float(np.mean(returns))


def test_ppo_learns_point_reach_and_random_policy_does_not(tmp_path: Path) -> None:
    # A uniformly random velocity walks about 0.06 sqrt(40) = 0.4 per axis in an episode,
    # which seldom meets a 0.1-radius goal at least 0.5 away; heading straight to the goal
    # takes at most 2.8 / 0.1 = 28 steps < 40, so a learned policy can win every episode,
    # collecting the shaped 10 x (distance - 0.1) > 4 plus the success bonus 1.
    rng = np.random.default_rng(2)
    random_success, random_return = evaluate(lambda obs: rng.uniform(-1, 1, (len(obs), 2)))
    assert random_success < 0.3 and random_return < 2.0

    result = train(small_config(), PointReachEnv(num_envs=16), tmp_path, progress_bar=False)
    assert result.iteration == 30 and result.env_steps == 30 * 16 * 32
    generator = torch.Generator().manual_seed(0)

    def sample_policy(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            distribution = result.actor(torch.from_numpy(obs))
            noise = torch.randn(distribution.mean.shape, generator=generator)
            return (distribution.mean + distribution.stddev * noise).numpy()

    def mean_policy(obs: np.ndarray) -> np.ndarray:
        return result.actor.deterministic_action(torch.from_numpy(obs)).numpy()

    trained_success, trained_return = evaluate(sample_policy)
    assert trained_success > 0.9 and trained_return > 8.0
    assert evaluate(mean_policy)[0] > 0.8

    rows = read_rows(tmp_path)
    assert len(rows) == 30
    for column in (
        "losses/pg_loss",
        "losses/v_dense_loss",
        "losses/v_sparse_loss",
        "losses/entropy",
        "losses/approx_kl",
        "charts/learning_rate",
        "charts/env_steps",
        "charts/success_rate",
        "charts/episode_return",
        "reward/progress",
        "reward/success",
        "info/success",
    ):
        assert column in rows[0], column


def test_same_seed_gives_identical_progress_rows(tmp_path: Path) -> None:
    config = small_config(num_iterations=3)
    train(config, PointReachEnv(num_envs=16), tmp_path / "a", progress_bar=False)
    train(config, PointReachEnv(num_envs=16), tmp_path / "b", progress_bar=False)
    assert read_rows(tmp_path / "a") == read_rows(tmp_path / "b")
    other_seed = small_config(num_iterations=3, seed=4)
    train(other_seed, PointReachEnv(num_envs=16), tmp_path / "c", progress_bar=False)
    assert read_rows(tmp_path / "a") != read_rows(tmp_path / "c")


class Killed(Exception):
    """Stands in for the process being killed."""


class CountingCallback(TrainCallback):
    """Counts rollouts (state that must survive a resume) and can 'kill' the run."""

    def __init__(self, kill_at_iteration: int | None = None) -> None:
        self.rollouts_seen = 0
        self.kill_at_iteration = kill_at_iteration

    def on_rollout_end(self, rollout: RolloutInfo, iteration: int) -> dict[str, float]:
        if iteration == self.kill_at_iteration:
            raise Killed
        assert rollout.policy_obs.shape == (32, 16, 4)
        assert rollout.info["final_critic_obs"].shape == (32, 16, 5)
        assert rollout.info["success"].shape == (32, 16)
        self.rollouts_seen += 1
        return {"test/rollouts_seen": self.rollouts_seen}

    def state_dict(self) -> dict[str, int]:
        return {"rollouts_seen": self.rollouts_seen}

    def load_state_dict(self, state: dict[str, int]) -> None:
        self.rollouts_seen = state["rollouts_seen"]


@pytest.mark.parametrize("noise_correlation", [0.0, 0.9])
def test_resume_after_kill_repeats_the_uninterrupted_run_exactly(
    tmp_path: Path, noise_correlation: float
) -> None:
    config = small_config(num_iterations=6, checkpoint_every=2, noise_correlation=noise_correlation)
    uninterrupted = train(
        config,
        PointReachEnv(16),
        tmp_path / "a",
        callbacks=[CountingCallback()],
        progress_bar=False,
    )

    # Killed during iteration 3: iterations 0-2 are logged, the last checkpoint is after 1.
    with pytest.raises(Killed):
        train(
            config,
            PointReachEnv(16),
            tmp_path / "b",
            callbacks=[CountingCallback(kill_at_iteration=3)],
            progress_bar=False,
        )
    assert len(read_rows(tmp_path / "b")) == 3
    resumed = train(
        config,
        PointReachEnv(16),
        tmp_path / "b",
        callbacks=[CountingCallback()],
        progress_bar=False,
    )

    rows_a, rows_b = read_rows(tmp_path / "a"), read_rows(tmp_path / "b")
    assert [row["iteration"] for row in rows_b] == [str(i) for i in range(6)]
    assert rows_a == rows_b
    assert float(rows_b[-1]["test/rollouts_seen"]) == 6
    assert resumed.env_steps == uninterrupted.env_steps
    for a, b in zip(
        uninterrupted.actor.state_dict().values(), resumed.actor.state_dict().values(), strict=True
    ):
        assert torch.equal(a, b)

    # Training further continues from iteration 6.
    train(
        small_config(num_iterations=7, checkpoint_every=2, noise_correlation=noise_correlation),
        PointReachEnv(16),
        tmp_path / "b",
        callbacks=[CountingCallback()],
        progress_bar=False,
    )
    assert [row["iteration"] for row in read_rows(tmp_path / "b")][-2:] == ["5", "6"]


def test_checkpoint_and_export_reproduce_actions_and_values(tmp_path: Path) -> None:
    config = small_config(num_iterations=2)
    result = train(config, PointReachEnv(16), tmp_path, progress_bar=False)
    obs = torch.from_numpy(np.random.default_rng(5).uniform(-1, 1, (64, 5)).astype(np.float32))
    expected_action = result.actor.deterministic_action(obs[:, :4])
    expected_values = result.critic(obs)

    actor = Actor(4, 2, [64, 64])
    critic = TwoHeadCritic(5, [64, 64])
    optimizer = torch.optim.Adam([*actor.parameters(), *critic.parameters()])
    progress = load_checkpoint(
        tmp_path / "checkpoint.pt",
        actor=actor,
        critic=critic,
        optimizer=optimizer,
        torch_generator=torch.Generator(),
    )
    assert progress.iteration == 2 and progress.env_steps == 2 * 512
    assert torch.equal(actor.deterministic_action(obs[:, :4]), expected_action)

    save_agent_export(tmp_path / "agent.pt", actor=actor, critic=critic, config=config)
    agent = load_agent_export(tmp_path / "agent.pt")
    assert torch.equal(agent.actor.deterministic_action(obs[:, :4]), expected_action)
    with torch.no_grad():
        for loaded, expected in zip(agent.critic(obs), expected_values, strict=True):
            assert torch.equal(loaded, expected)
    assert yaml_load_typed(schema=PPOConfig, data=agent.config_yaml) == config
    # No optimiser moments: the export is well under the checkpoint's size.
    assert (tmp_path / "agent.pt").stat().st_size < (tmp_path / "checkpoint.pt").stat().st_size


def test_gae_closed_form_on_three_steps() -> None:
    # Env 0 runs on; env 1 terminates at step 1 (no bootstrap) and is truncated at step 2 with
    # a final-state value of 4. gamma = 0.9, lambda = 0.8, so gamma lambda = 0.72.
    rewards = np.array([[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]], dtype=np.float32)
    values = np.array([[0.5, 0.5], [1.0, 1.0], [1.5, 1.5]], dtype=np.float32)
    dones = np.array([[False, False], [False, True], [False, True]])
    done_values = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 4.0]], dtype=np.float32)
    last_values = np.array([2.0, 2.0], dtype=np.float32)
    advantages, returns = compute_gae(
        rewards, values, dones, last_values, done_values, gamma=0.9, gae_lambda=0.8
    )
    # Env 0: deltas 1 + 0.9 - 0.5 = 1.4, 2 + 1.35 - 1 = 2.35, 3 + 1.8 - 1.5 = 3.3.
    # Env 1: deltas 1.4, 2 + 0 - 1 = 1.0, 3 + 0.9 x 4 - 1.5 = 5.1; no carry across dones.
    expected = np.array([[1.4 + 0.72 * 4.726, 2.12], [2.35 + 0.72 * 3.3, 1.0], [3.3, 5.1]])
    np.testing.assert_allclose(advantages, expected, rtol=1e-6)
    np.testing.assert_allclose(returns, expected + values, rtol=1e-6)

    # With lambda = 1 the return is the discounted sum of rewards plus the bootstrap.
    _, returns = compute_gae(
        rewards, values, dones, last_values, done_values, gamma=0.9, gae_lambda=1.0
    )
    np.testing.assert_allclose(returns[0, 0], 1 + 0.9 * 2 + 0.81 * 3 + 0.729 * 2, rtol=1e-6)


def test_kl_adaptive_learning_rate() -> None:
    config = PPOConfig()  # threshold 0.016
    assert kl_adaptive_learning_rate(1e-3, 0.04, config) == pytest.approx(1e-3 / 1.5)
    assert kl_adaptive_learning_rate(1e-3, 0.004, config) == pytest.approx(1.5e-3)
    assert kl_adaptive_learning_rate(1e-3, 0.016, config) == 1e-3
    assert kl_adaptive_learning_rate(config.max_learning_rate, 0.0, config) == 1e-2


def test_running_normalizer_matches_batch_statistics() -> None:
    rng = np.random.default_rng(0)
    data = rng.normal(3.0, 2.0, (300, 4))
    normalizer = RunningObsNormalizer(4)
    for chunk in np.split(data, [50, 170]):
        normalizer.update(torch.from_numpy(chunk))
    np.testing.assert_allclose(normalizer.mean.numpy(), data.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(normalizer.var.numpy(), data.var(axis=0), rtol=1e-12)
    assert "mean" in normalizer.state_dict() and normalizer.state_dict()["count"] == 300


def test_config_loads_from_yaml() -> None:
    config = yaml_load_typed(
        schema=PPOConfig, data="learning_rate: 0.002\nactor_hidden_sizes: [64, 64]\n"
    )
    assert config.learning_rate == 0.002 and config.actor_hidden_sizes == [64, 64]
    assert config.critic_hidden_sizes == [512, 512, 256, 128]


def test_bad_config_and_mismatched_checkpoint_raise_value_error(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"learning_rate must be positive; got -0\.001"):
        train(small_config(learning_rate=-1e-3), PointReachEnv(16), tmp_path, progress_bar=False)
    with pytest.raises(ValueError, match="minibatch_size=100"):
        train(small_config(minibatch_size=100), PointReachEnv(16), tmp_path, progress_bar=False)

    train(small_config(num_iterations=1), PointReachEnv(16), tmp_path, progress_bar=False)
    with pytest.raises(ValueError, match=r"obs_dim=4 \(this run: 6\)"):
        train(
            small_config(num_iterations=2),
            PointReachEnv(16, policy_obs_dim=6),
            tmp_path,
            progress_bar=False,
        )


def head_for_origin(obs: np.ndarray, student_actions: np.ndarray | None = None) -> np.ndarray:
    """A teacher for `PointReachEnv` that heads for the origin, not for the rewarded goal."""
    return np.clip(-2.0 * obs[:, 2:4], -1.0, 1.0)


def test_imitation_term_pulls_the_actor_to_the_teacher_and_needs_one(tmp_path: Path) -> None:
    # The teacher heads for the origin, not the goal the reward pays for: only the imitation
    # term can teach that, so a run without it stays far from the teacher's actions.
    def distance_to_teacher(actor: Actor) -> float:
        obs = PointReachEnv(num_envs=256).reset(seed=7).policy_obs
        with torch.no_grad():
            mean = actor(torch.from_numpy(obs)).mean.numpy()
        return float(np.sqrt(np.square(mean - head_for_origin(obs)).sum(axis=1).mean()))

    config = small_config(num_iterations=10, imitation_coef=10.0)
    imitated = train(
        config, PointReachEnv(16), tmp_path / "a", progress_bar=False, teacher=head_for_origin
    )
    # On the states the student visits (near the origin, where it heads), the squared
    # distance falls from ~0.7 to below 0.01; on fresh uniform states it generalises less.
    losses = [float(row["losses/imitation_loss"]) for row in read_rows(tmp_path / "a")]
    assert losses[0] > 0.5 and losses[-1] < 0.01
    plain = train(
        small_config(num_iterations=10), PointReachEnv(16), tmp_path / "b", progress_bar=False
    )
    assert distance_to_teacher(plain.actor) > 3 * distance_to_teacher(imitated.actor)
    assert "losses/imitation_loss" not in read_rows(tmp_path / "b")[0]

    with pytest.raises(ValueError, match=r"imitation_coef=10.0 needs teacher actions"):
        train(config, PointReachEnv(16), tmp_path / "c", progress_bar=False)


def labels_first_half(action: Callable[[np.ndarray], np.ndarray]) -> Teacher:
    """A teacher acting by `action` on the first half of the envs, leaving the rest NaN."""

    def teacher(obs: np.ndarray, student_actions: np.ndarray) -> np.ndarray:
        labels = np.full((len(obs), 2), np.nan)
        labels[: len(obs) // 2] = action(obs[: len(obs) // 2])
        return labels

    return teacher


def test_the_teacher_is_given_the_students_mean_action_clipped() -> None:
    seen = []

    def recording_teacher(obs: np.ndarray, student_actions: np.ndarray) -> np.ndarray:
        seen.append((obs.copy(), student_actions.copy()))
        return np.zeros((len(obs), 2))

    collector = RolloutCollector(PointReachEnv(num_envs=8), recording_teacher)
    collector.reset(seed=0)
    actor = Actor(4, 2, [16], generator=torch.Generator().manual_seed(0))
    collector.collect(actor, num_steps=3, seed=1, action_bound=0.002)
    assert len(seen) == 3
    for obs, student_actions in seen:
        with torch.no_grad():
            mean = actor(torch.from_numpy(obs.astype(np.float32))).mean.numpy()
        assert np.abs(mean).max() > 0.002  # some are clipped (the initial means are small)
        np.testing.assert_allclose(student_actions, np.clip(mean, -0.002, 0.002), atol=1e-9)


def test_a_driving_teacher_acts_on_the_copies_it_labels() -> None:
    env = PointReachEnv(num_envs=8)
    collector = RolloutCollector(env, labels_first_half(head_for_origin), teacher_drives=True)
    collector.reset(seed=0)
    actor = Actor(4, 2, [16], generator=torch.Generator().manual_seed(0))
    rollout = collector.collect(actor, num_steps=5, seed=1)
    assert rollout.driven.shape == (5, 8)
    assert rollout.driven[:, :4].all() and not rollout.driven[:, 4:].any()
    np.testing.assert_allclose(rollout.actions[:, :4], rollout.teacher_actions[:, :4], atol=1e-6)
    np.testing.assert_allclose(
        rollout.actions[:, 4:], np.clip(rollout.sampled_actions[:, 4:], -1, 1), atol=1e-6
    )
    # The driven points head for the origin: after 5 steps they are closer to it.
    assert np.all(np.abs(env._position[:4]) <= np.abs(rollout.policy_obs[0, :4, 2:4]) + 1e-6)
    with pytest.raises(ValueError, match=r"teacher_drives=True needs a teacher"):
        RolloutCollector(env, None, teacher_drives=True)


def test_ppo_learns_only_from_the_students_steps(tmp_path: Path) -> None:
    # Two runs whose teachers drive the first 8 envs differently (standing still, creeping):
    # neither reaches a goal in the 8 steps, so the student's 8 envs see the same episodes.
    # If the driven steps entered the PPO update, the two actors would differ after it.
    def run(name: str, creep: float) -> TrainResult:
        teacher = labels_first_half(lambda obs: np.full((len(obs), 2), creep))
        config = small_config(num_iterations=1, rollout_steps=8, num_epochs=2, minibatch_size=32)
        return train(
            config, PointReachEnv(16), tmp_path / name, progress_bar=False,
            teacher=teacher, teacher_drives=True,
        )  # fmt: skip

    still, creeping = run("still", 0.0), run("creeping", 0.01)
    for a, b in zip(still.actor.parameters(), creeping.actor.parameters(), strict=True):
        assert torch.equal(a, b)
    for a, b in zip(still.critic.parameters(), creeping.critic.parameters(), strict=True):
        assert torch.equal(a, b)
    # A run that drives differently does change the update.
    config = small_config(num_iterations=1, rollout_steps=8, num_epochs=2, minibatch_size=32)
    plain = train(config, PointReachEnv(16), tmp_path / "plain", progress_bar=False)
    assert not all(
        torch.equal(a, b)
        for a, b in zip(still.actor.parameters(), plain.actor.parameters(), strict=True)
    )


def test_the_students_statistics_leave_the_driven_copies_out(tmp_path: Path) -> None:
    # A teacher heading straight for each goal drives half the envs; the untrained student
    # seldom reaches its goal: the two success rates are logged apart.
    def head_for_goal(obs: np.ndarray, student_actions: np.ndarray | None = None) -> np.ndarray:
        return np.clip(10.0 * obs[:, :2], -1.0, 1.0)

    config = small_config(num_iterations=2, rollout_steps=64, learning_rate=1e-6,
                          min_learning_rate=1e-6)  # fmt: skip
    train(config, PointReachEnv(16), tmp_path / "a", progress_bar=False,
          teacher=labels_first_half(head_for_goal), teacher_drives=True)  # fmt: skip
    rows = read_rows(tmp_path / "a")
    teacher_rate = np.mean([float(r["charts/teacher_success_rate"]) for r in rows])
    student_rate = np.nanmean([float(r["charts/success_rate"]) for r in rows])
    assert teacher_rate > 0.95 and student_rate < 0.3
    with pytest.raises(ValueError, match=r"the teacher drove every env step"):
        train(small_config(num_iterations=1), PointReachEnv(16), tmp_path / "b",
              progress_bar=False, teacher=head_for_goal, teacher_drives=True)  # fmt: skip


def test_the_imitation_replay_draws_only_the_labelled_states() -> None:
    # A teacher that labels some copies only leaves NaN in the others' rows.
    replay = ImitationReplay(capacity=2)
    obs = torch.arange(8.0).reshape(4, 2)
    actions = torch.tensor([[1.0], [float("nan")], [3.0], [float("nan")]])
    replay.add(obs, actions)
    drawn_obs, drawn_actions = replay.sample(64, torch.Generator().manual_seed(0))
    assert torch.isfinite(drawn_actions).all()
    assert set(drawn_obs[:, 0].tolist()) == {0.0, 4.0}  # rows 0 and 2
    assert torch.equal(drawn_actions[:, 0], drawn_obs[:, 0] / 2 + 1)


def test_run_with_an_imitation_replay_resumes_exactly(tmp_path: Path) -> None:
    def config(num_iterations: int) -> PPOConfig:
        return small_config(
            num_iterations=num_iterations,
            checkpoint_every=2,
            imitation_coef=1.0,
            imitation_replay_rollouts=3,
        )

    train(config(5), PointReachEnv(16), tmp_path / "a", progress_bar=False, teacher=head_for_origin)
    train(config(4), PointReachEnv(16), tmp_path / "b", progress_bar=False, teacher=head_for_origin)
    train(config(5), PointReachEnv(16), tmp_path / "b", progress_bar=False, teacher=head_for_origin)
    assert read_rows(tmp_path / "a") == read_rows(tmp_path / "b")
    with pytest.raises(ValueError, match=r"imitation_replay_rollouts must be at least 1; got 0"):
        small_config(imitation_replay_rollouts=0).validate()


def test_env_batch_with_nan_is_reported(tmp_path: Path) -> None:
    class NaNEnv(PointReachEnv):
        def step(self, actions: np.ndarray) -> StepBatch:
            batch = super().step(actions)
            batch.reward_dense[3] = np.nan
            return batch

    with pytest.raises(ValueError, match=r"reward_dense is not finite in envs \[3\]"):
        train(small_config(num_iterations=1), NaNEnv(16), tmp_path, progress_bar=False)


def test_correlated_noise_keeps_unit_variance_has_the_lag_one_correlation_and_restarts():
    from drake_dex.learning.rollout import correlated_noise

    generator = torch.Generator().manual_seed(0)
    correlation, steps = 0.9, 20000
    noise, samples = None, []
    for _ in range(steps):
        noise = correlated_noise(
            noise, torch.randn((2, 3), generator=generator), correlation, np.zeros(2, bool)
        )
        samples.append(noise.numpy().copy())
    x = np.stack(samples)  # (T, 2, 3)
    assert abs(x.var() - 1.0) < 0.1  # still N(0, 1): the Gaussian policy's log-probs hold
    lag1 = np.mean(x[1:] * x[:-1]) / x.var()
    assert abs(lag1 - correlation) < 0.02
    fresh = torch.randn((2, 3), generator=generator)
    restarted = correlated_noise(noise, fresh, correlation, np.array([True, False]))
    assert torch.equal(restarted[0], fresh[0]) and not torch.equal(restarted[1], fresh[1])
    assert correlated_noise(noise, fresh, 0.0, np.zeros(2, bool)) is fresh  # CleanRL's noise
