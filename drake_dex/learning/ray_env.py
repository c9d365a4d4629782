"""`RayBatchedEnv`: the `BatchedEnv` of `SubprocessBatchedEnv`, with Ray actors as workers.

For users who outgrow one machine: each worker env lives in a Ray actor (one CPU each), on
any node of the cluster that `ray.init` connects to. Worker w is built by
`env_factory(w, seed)` and reset with the same derived seed as in `SubprocessBatchedEnv`, so
for the same factory, worker count and seeds both give the same batches.

Needs the optional extra: `pip install "drake-dex[ray]"`.
"""

from typing import Any

import numpy as np

from drake_dex.learning.batched_env import (
    BatchedEnvFactory,
    ConcatenatedWorkers,
    StepBatch,
    WorkerError,
)
from drake_dex.parallel import init_ray

__all__ = ["RayBatchedEnv"]


class _EnvActor:
    """Holds one worker's env; its methods are the worker protocol."""

    def __init__(self, env_factory: BatchedEnvFactory, worker_index: int, seed: int) -> None:
        from drake_dex.learning.rollout import make_collector

        self._env = env_factory(worker_index, seed)
        self._collector = make_collector(self._env, env_factory)

    def dims(self) -> tuple[int, int, int, int]:
        env = self._env
        return env.num_envs, env.policy_obs_dim, env.critic_obs_dim, env.action_dim

    def reset(self, seed: int) -> StepBatch:
        return self._collector.reset(seed)

    def step(self, actions: np.ndarray) -> StepBatch:
        return self._collector.step(actions)

    def collect(self, *request: Any) -> Any:
        return self._collector.collect(*request)

    def call(self, method_name: str, args: tuple, kwargs: dict) -> Any:
        return getattr(self._env, method_name)(*args, **kwargs)


class RayBatchedEnv(ConcatenatedWorkers):
    """A `BatchedEnv` over `num_workers` Ray actors, concatenated in worker order."""

    def __init__(
        self,
        env_factory: BatchedEnvFactory,
        num_workers: int,
        *,
        seed: int = 0,
        address: str | None = None,
    ) -> None:
        """Connects to Ray, starts the actors and waits until each has built its env.

        Args:
            env_factory: Picklable `(worker_index, seed) -> BatchedEnv`.
            num_workers: Number of actors, at least 1.
            seed: Passed to every factory call.
            address: Ray cluster address (None: RAY_ADDRESS, else a local instance).
        """
        if num_workers < 1:
            raise ValueError(f"num_workers must be at least 1; got {num_workers}")
        self._ray = init_ray(address, num_cpus=num_workers)
        actor_class = self._ray.remote(num_cpus=1)(_EnvActor)
        self._actors = [actor_class.remote(env_factory, w, seed) for w in range(num_workers)]
        self._closed = False
        self._adopt_dims(self._get([actor.dims.remote() for actor in self._actors]))

    def reset(self, seed: int) -> StepBatch:
        """Resets every worker with the seed `SubprocessBatchedEnv` derives from (seed, w)."""
        seeds = self._worker_seeds(seed)
        return StepBatch.concatenate(
            self._get([actor.reset.remote(s) for actor, s in zip(self._actors, seeds, strict=True)])
        )

    def step(self, actions: np.ndarray) -> StepBatch:
        """Steps every worker with its slice of `actions` (N, A)."""
        rows = self._split_actions(actions)
        return StepBatch.concatenate(
            self._get([a.step.remote(r) for a, r in zip(self._actors, rows, strict=True)])
        )

    def call(self, method_name: str, *args: Any, **kwargs: Any) -> list[Any]:
        """Calls `method_name(*args, **kwargs)` on every worker's env; results in worker order."""
        return self._get([actor.call.remote(method_name, args, kwargs) for actor in self._actors])

    def _each_worker(self, command: str, payloads: list[Any]) -> list[Any]:
        return self._get(
            [
                getattr(actor, command).remote(*payload)
                for actor, payload in zip(self._actors, payloads, strict=True)
            ]
        )

    def close(self) -> None:
        """Ends the actors (idempotent); the Ray connection stays for other users."""
        if self._closed:
            return
        self._closed = True
        for actor in self._actors:
            self._ray.kill(actor)

    def __enter__(self) -> "RayBatchedEnv":
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def _get(self, refs: list) -> list[Any]:
        if self._closed:
            raise RuntimeError("RayBatchedEnv is closed")
        try:
            return self._ray.get(refs)
        except self._ray.exceptions.RayError as error:
            raise WorkerError(f"a Ray worker failed:\n{error}") from error
