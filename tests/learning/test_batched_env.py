"""StepBatch checks and SubprocessBatchedEnv: order, seeding, errors, shutdown."""

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from drake_dex.learning.batched_env import StepBatch, SubprocessBatchedEnv, WorkerError


class TaggedEnv:
    """Four envs whose policy observation is (worker index, env index, seed or action, steps).

    An action below -100 raises, standing in for a failed simulation step; one above 100
    sleeps a minute, standing in for a long rollout.
    """

    def __init__(self, worker_index: int) -> None:
        self.worker_index = worker_index
        self.num_envs = 4
        self.policy_obs_dim = 4
        self.critic_obs_dim = 5
        self.action_dim = 1
        self._steps = 0

    def _batch(self, value: np.ndarray) -> StepBatch:
        policy_obs = np.stack(
            [
                np.full(4, self.worker_index),
                np.arange(4),
                value,
                np.full(4, self._steps),
            ],
            axis=1,
        ).astype(np.float32)
        critic_obs = np.concatenate([policy_obs, np.ones((4, 1), np.float32)], axis=1)
        zeros = np.zeros(4, np.float32)
        done = np.zeros(4, bool)
        info = {"success": np.full(4, self.worker_index == 1), "reward/term": zeros + 0.5}
        return StepBatch(policy_obs, critic_obs, zeros, zeros.copy(), done, done.copy(), info)

    def reset(self, seed: int) -> StepBatch:
        self._steps = 0
        return self._batch(np.full(4, seed % 1000))

    def step(self, actions: np.ndarray) -> StepBatch:
        if np.any(actions < -100):
            raise ValueError(f"action {actions.min()} below -100 in worker {self.worker_index}")
        if np.any(actions > 100):
            time.sleep(60.0)
        self._steps += 1
        return self._batch(actions[:, 0])

    def process_id(self) -> int:
        return os.getpid()


def make_tagged_env(worker_index: int, seed: int) -> TaggedEnv:
    return TaggedEnv(worker_index)


def make_env_failing_in_worker_1(worker_index: int, seed: int) -> TaggedEnv:
    if worker_index == 1:
        raise RuntimeError("no hand model for worker 1")
    return TaggedEnv(worker_index)


def test_workers_batches_are_concatenated_in_worker_order() -> None:
    with SubprocessBatchedEnv(make_tagged_env, num_workers=2, seed=7) as env:
        dims = (env.num_envs, env.policy_obs_dim, env.critic_obs_dim, env.action_dim)
        assert dims == (8, 4, 5, 1)
        batch = env.reset(seed=3)
        np.testing.assert_array_equal(batch.policy_obs[:, 0], [0, 0, 0, 0, 1, 1, 1, 1])
        np.testing.assert_array_equal(batch.policy_obs[:, 1], [0, 1, 2, 3, 0, 1, 2, 3])
        # Each worker gets its own seed, the same one for the same batch seed.
        worker_seeds = batch.policy_obs[[0, 4], 2]
        assert worker_seeds[0] != worker_seeds[1]
        np.testing.assert_array_equal(env.reset(seed=3).policy_obs[[0, 4], 2], worker_seeds)

        # Row i of the actions must reach env i: worker 1 gets rows 4-7.
        batch = env.step(np.arange(8, dtype=np.float32)[:, None])
        np.testing.assert_array_equal(batch.policy_obs[:, 2], np.arange(8))
        batch.check(num_envs=8, policy_obs_dim=4, critic_obs_dim=5)
        np.testing.assert_array_equal(batch.info["success"], [False] * 4 + [True] * 4)
        assert batch.info["reward/term"].shape == (8,)

        assert len(set(env.call("process_id"))) == 2


def test_rollouts_collected_in_the_workers_equal_in_process_ones_with_their_seeds() -> None:
    """`collect` runs the sampling loop inside each worker with a copy of the actor; worker w's
    part is what a `RolloutCollector` on the same env gives with the seed derived for w."""
    from drake_dex.learning.networks import Actor
    from drake_dex.learning.rollout import RolloutCollector

    actor = Actor(4, 1, [8], init_log_std=-1.0, generator=torch.Generator().manual_seed(0))
    with SubprocessBatchedEnv(make_tagged_env, num_workers=2, seed=7) as env:
        env.reset(seed=3)
        env.collect(actor, 3, seed=11)  # the workers keep their envs' state between rollouts
        got = env.collect(actor, 5, seed=12, noise_correlation=0.5, action_bound=0.3)
        reset_seeds, rollout_seeds = env._worker_seeds(3), env._worker_seeds(12)
    assert got.policy_obs.shape == (5, 8, 4) and got.last_critic_obs.shape == (8, 5)
    for w in range(2):
        collector = RolloutCollector(TaggedEnv(w))
        collector.reset(reset_seeds[w])
        collector.collect(actor, 3, env._worker_seeds(11)[w])
        want = collector.collect(
            actor, 5, rollout_seeds[w], noise_correlation=0.5, action_bound=0.3
        )
        rows = slice(4 * w, 4 * w + 4)
        np.testing.assert_array_equal(got.sampled_actions[:, rows], want.sampled_actions)
        np.testing.assert_array_equal(got.log_probs[:, rows], want.log_probs)
        np.testing.assert_array_equal(got.info["success"][:, rows], want.info["success"])
    # The env saw the clipped actions (policy_obs[:, 2] echoes them) and steps counted on.
    assert np.abs(got.actions).max() <= 0.3 + 1e-7
    np.testing.assert_array_equal(got.policy_obs[1:, :, 2], got.actions[:-1, :, 0])
    np.testing.assert_array_equal(got.policy_obs[0, :, 3], np.full(8, 3))


class TaggedEnvFactory:
    """Builds `TaggedEnv`s, and a teacher for each that reads the env it was built for."""

    def __call__(self, worker_index: int, seed: int) -> TaggedEnv:
        return TaggedEnv(worker_index)

    def make_teacher(self, env: TaggedEnv):
        # Worker index x 10 + step count: labels only the worker's own env state can give.
        return lambda policy_obs, student_actions: np.full(
            (env.num_envs, 1), env.worker_index * 10 + env._steps
        )


def test_worker_teachers_label_each_rollout_step_in_the_state_the_student_acted_in() -> None:
    from drake_dex.learning.networks import Actor

    actor = Actor(4, 1, [8], generator=torch.Generator().manual_seed(0))
    with SubprocessBatchedEnv(TaggedEnvFactory(), num_workers=2, seed=7) as env:
        env.reset(seed=3)
        with_teacher = env.collect(actor, 3, seed=11)
    assert with_teacher.teacher_actions.shape == (3, 8, 1)
    # Step t acts in the state after t steps: worker w's label is 10 w + t.
    want = np.repeat([0, 10], 4)[None, :, None] + np.arange(3)[:, None, None]
    np.testing.assert_array_equal(with_teacher.teacher_actions, want)
    with SubprocessBatchedEnv(make_tagged_env, num_workers=2, seed=7) as env:
        env.reset(seed=3)
        assert env.collect(actor, 3, seed=11).teacher_actions.shape == (3, 8, 0)


def test_ppo_trains_on_workers_and_logs_their_info(tmp_path: Path) -> None:
    # Imported here: the workers import this module, and need not load torch and Drake.
    from drake_dex.learning.ppo import PPOConfig, train

    config = PPOConfig(
        num_iterations=2,
        rollout_steps=4,
        minibatch_size=16,
        actor_hidden_sizes=[8],
        critic_hidden_sizes=[8],
        tensorboard=False,
    )
    with SubprocessBatchedEnv(make_tagged_env, num_workers=2) as env:
        result = train(config, env, tmp_path, progress_bar=False)
    assert result.env_steps == 2 * 4 * 8
    with open(tmp_path / "progress.csv") as file:
        header, *rows = file.read().splitlines()
    columns = header.split(",")
    assert len(rows) == 2
    # Every env reports reward/term 0.5; worker 1's four of eight envs report success.
    last = dict(zip(columns, rows[-1].split(","), strict=True))
    assert float(last["reward/term"]) == 0.5 and float(last["info/success"]) == 0.5


def test_worker_exception_is_reraised_with_its_traceback() -> None:
    with SubprocessBatchedEnv(make_tagged_env, num_workers=2) as env:
        env.reset(seed=0)
        actions = np.zeros((8, 1), np.float32)
        actions[5] = -1000.0
        with pytest.raises(WorkerError) as error:
            env.step(actions)
        message = str(error.value)
        assert "worker 1 raised" in message and "worker 0" not in message
        assert "ValueError: action -1000.0 below -100 in worker 1" in message
        assert "in step" in message  # The worker's traceback names the failing function.
        # The pipes stay in step: the env keeps working after the error.
        batch = env.step(np.ones((8, 1), np.float32))
        assert batch.policy_obs[:, 3].tolist() == [2] * 4 + [1] * 4


def test_factory_error_is_reraised() -> None:
    with pytest.raises(WorkerError, match="no hand model for worker 1"):
        SubprocessBatchedEnv(make_env_failing_in_worker_1, num_workers=2)


def test_close_stops_workers_and_is_idempotent(processes_end) -> None:
    env = SubprocessBatchedEnv(make_tagged_env, num_workers=2, start_method="spawn")
    process_ids = env.call("process_id")
    env.close()
    env.close()
    assert processes_end(process_ids, 0.0)
    with pytest.raises(RuntimeError, match="closed"):
        env.reset(seed=0)


def test_bad_arguments_raise_value_error() -> None:
    with pytest.raises(ValueError, match="start_method 'fork' is not one of: forkserver, spawn"):
        SubprocessBatchedEnv(make_tagged_env, num_workers=1, start_method="fork")
    with pytest.raises(ValueError, match="num_workers must be at least 1; got 0"):
        SubprocessBatchedEnv(make_tagged_env, num_workers=0)
    with SubprocessBatchedEnv(make_tagged_env, num_workers=1) as env:
        with pytest.raises(ValueError, match=r"actions have shape \(3, 1\); expected \(4, 1\)"):
            env.step(np.zeros((3, 1), np.float32))


def test_step_batch_check_and_concatenate_name_the_bad_field() -> None:
    batch = TaggedEnv(0).reset(seed=0)
    with pytest.raises(ValueError, match=r"StepBatch.critic_obs has shape \(4, 5\); expected"):
        batch.check(num_envs=4, policy_obs_dim=4, critic_obs_dim=6)
    batch.critic_obs[2, 1] = np.inf
    with pytest.raises(ValueError, match=r"critic_obs is not finite in envs \[2\]"):
        batch.check(num_envs=4, policy_obs_dim=4, critic_obs_dim=5)
    other = TaggedEnv(1).reset(seed=0)
    del other.info["success"]
    with pytest.raises(ValueError, match="batch 1 has info keys"):
        StepBatch.concatenate([batch, other])


@pytest.mark.parametrize("busy", [False, True])
def test_workers_exit_when_the_parent_is_killed(busy: bool, processes_end) -> None:
    # The parent dies by SIGKILL, so nothing of its own runs: the closed pipe tells an idle
    # worker; a busy one, which would go on with its minute-long step and never read the
    # pipe, learns it from its thread waiting on the parent's sentinel.
    script = textwrap.dedent(
        """
        import os, signal, sys, threading, time
        import numpy as np
        sys.path.insert(0, sys.argv[1])
        from test_batched_env import make_tagged_env
        from drake_dex.learning.batched_env import SubprocessBatchedEnv
        env = SubprocessBatchedEnv(make_tagged_env, num_workers=2)
        print(*env.call("process_id"), flush=True)
        if sys.argv[2] == "busy":
            threading.Thread(target=env.step, args=(np.full((8, 1), 1e3),), daemon=True).start()
            time.sleep(1.0)
        os.kill(os.getpid(), signal.SIGKILL)
        """
    )
    parent = subprocess.run(
        [sys.executable, "-c", script, str(Path(__file__).parent), "busy" if busy else "idle"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert parent.returncode == -signal.SIGKILL, parent.stderr
    worker_ids = [int(word) for word in parent.stdout.split()]
    assert len(worker_ids) == 2
    assert processes_end(worker_ids, 10.0)


def test_ray_actors_give_the_same_batches_as_worker_processes() -> None:
    ray = pytest.importorskip("ray")
    from drake_dex.learning.ray_env import RayBatchedEnv

    # Ray workers cannot import test modules: send this one's classes by value.
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    from drake_dex.learning.networks import Actor

    actor = Actor(4, 1, [8], generator=torch.Generator().manual_seed(0))
    actions = np.arange(8, dtype=np.float32)[:, None]
    with SubprocessBatchedEnv(make_tagged_env, num_workers=2, seed=7) as env:
        expected = [env.reset(seed=3), env.step(actions)]
        expected_rollout = env.collect(actor, 4, seed=5)
    with RayBatchedEnv(make_tagged_env, num_workers=2, seed=7) as env:
        assert (env.num_envs, env.policy_obs_dim, env.critic_obs_dim) == (8, 4, 5)
        got = [env.reset(seed=3), env.step(actions)]
        rollout = env.collect(actor, 4, seed=5)
        np.testing.assert_array_equal(rollout.sampled_actions, expected_rollout.sampled_actions)
        np.testing.assert_array_equal(rollout.policy_obs, expected_rollout.policy_obs)
        assert len(set(env.call("process_id"))) == 2
        with pytest.raises(WorkerError, match="below -100"):
            env.step(np.full((8, 1), -200.0, np.float32))
    for want, have in zip(expected, got, strict=True):
        np.testing.assert_array_equal(want.policy_obs, have.policy_obs)
        np.testing.assert_array_equal(want.info["success"], have.info["success"])
