"""The batched environment interface the learning code trains against, and a multi-process runner.

A `BatchedEnv` steps N environments in lockstep and returns one `StepBatch` of numpy arrays.
The trainer (`drake_dex.learning.ppo`) only ever sees this interface, so the Drake in-hand
environment, a toy point mass in a test and a `SubprocessBatchedEnv` of several workers are
interchangeable. The multi-worker envs also `collect` whole rollouts inside their workers
(`drake_dex.learning.rollout`), which the trainer uses instead of stepping them in lockstep.

Auto-reset semantics (gymnasium's `AutoresetMode.SAME_STEP`, not its default `NEXT_STEP`):
`step(actions)` applies `actions[i]` to env i and returns, for that transition, its rewards and
its `terminated[i]` / `truncated[i]` flags. Where env i is done (either flag), the env has
already reset it, and `policy_obs[i]` / `critic_obs[i]` are the FIRST observation of the next
episode; the last observation of the ended episode is not returned, with one exception below.
So every `step` returns an observation the policy can act on next, and there is no step whose
action is ignored. `info` arrays describe the transition that just happened (e.g.
`info["success"][i]` is about the episode that ended, not the one that starts).

Bootstrapping a truncated episode (time limit, not a failure) needs the value of the state it
was cut in. An env that wants this returns `info["final_critic_obs"]` (N, C): row i is the
critic observation of the ended episode's last state where `truncated[i]`; other rows are
ignored (any finite values). Without that key, the trainer treats truncation like termination
(no bootstrap), which biases values low near the time limit but is otherwise safe.

Keys of `info` that the trainer reads:
    "final_critic_obs" (N, C): see above.
    "success" (N,): whether the attempt judged at this step succeeded (bool or 0/1).
    "success_evaluated" (N,) bool: where an attempt is judged; defaults to
        `terminated | truncated`. An env whose episodes hold several goal attempts (the in-hand
        task draws a new goal on success and continues) sets it at each judged attempt.
Every other one-dimensional info array (N,) is logged by the trainer as its mean over the
rollout, under its own name if it has a namespace ("reward/rotation") and under "info/<key>"
otherwise ("info/drop"). All info arrays, whatever their shape, are handed to training
callbacks stacked over the rollout, which is how the pose estimator gets its sequences. An env
must return the same info keys at every `step`.
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.connection
import multiprocessing.process
import signal
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from drake_dex.parallel import end_with_parent, forkserver_context

__all__ = [
    "BatchedEnv",
    "BatchedEnvFactory",
    "StepBatch",
    "SubprocessBatchedEnv",
    "WorkerError",
]


@dataclass
class StepBatch:
    """What a `BatchedEnv` returns from `reset` and `step`, for N environments.

    After `reset` the rewards are zero and both done flags are False.
    """

    policy_obs: np.ndarray
    """(N, P) float32: the policy's input."""
    critic_obs: np.ndarray
    """(N, C) float32: the critic's input (asymmetric; may hold the same values as policy_obs)."""
    reward_dense: np.ndarray
    """(N,) float: dense (shaping) reward of the transition."""
    reward_sparse: np.ndarray
    """(N,) float: sparse (success) reward of the transition."""
    terminated: np.ndarray
    """(N,) bool: the episode ended in a terminal state (no bootstrap)."""
    truncated: np.ndarray
    """(N,) bool: the episode was cut (time limit); see `info["final_critic_obs"]`."""
    info: dict[str, np.ndarray] = field(default_factory=dict)
    """Per-env arrays with leading dimension N; see the module docstring for reserved keys."""

    @property
    def num_envs(self) -> int:
        """The number of environments N in this batch."""
        return self.policy_obs.shape[0]

    def check(self, num_envs: int, policy_obs_dim: int, critic_obs_dim: int) -> None:
        """Raises ValueError naming the first field with a wrong shape or a non-finite value.

        Args:
            num_envs: Expected N.
            policy_obs_dim: Expected P.
            critic_obs_dim: Expected C.
        """
        expected_shapes = {
            "policy_obs": (num_envs, policy_obs_dim),
            "critic_obs": (num_envs, critic_obs_dim),
            "reward_dense": (num_envs,),
            "reward_sparse": (num_envs,),
            "terminated": (num_envs,),
            "truncated": (num_envs,),
        }
        for name, shape in expected_shapes.items():
            value = np.asarray(getattr(self, name))
            if value.shape != shape:
                raise ValueError(f"StepBatch.{name} has shape {value.shape}; expected {shape}")
            if value.dtype.kind == "f" and not np.all(np.isfinite(value)):
                bad_envs = np.flatnonzero(~np.isfinite(value).reshape(num_envs, -1).all(axis=1))
                raise ValueError(f"StepBatch.{name} is not finite in envs {bad_envs.tolist()}")
        for key, value in self.info.items():
            if np.shape(value)[:1] != (num_envs,):
                raise ValueError(
                    f"StepBatch.info[{key!r}] has shape {np.shape(value)}; expected leading "
                    f"dimension num_envs={num_envs}"
                )
        if "final_critic_obs" in self.info:
            final_shape = np.shape(self.info["final_critic_obs"])
            if final_shape != (num_envs, critic_obs_dim):
                raise ValueError(
                    f"StepBatch.info['final_critic_obs'] has shape {final_shape}; expected "
                    f"{(num_envs, critic_obs_dim)}"
                )

    @staticmethod
    def concatenate(batches: Sequence[StepBatch]) -> StepBatch:
        """Stacks batches of disjoint environments into one, in the given order.

        Args:
            batches: At least one batch; all must carry the same info keys.

        Returns:
            A batch whose N is the sum of the inputs' N.
        """
        info_keys = set(batches[0].info)
        for index, batch in enumerate(batches):
            if set(batch.info) != info_keys:
                raise ValueError(
                    f"batch {index} has info keys {sorted(batch.info)}; batch 0 has "
                    f"{sorted(info_keys)}"
                )
        return StepBatch(
            policy_obs=np.concatenate([b.policy_obs for b in batches]),
            critic_obs=np.concatenate([b.critic_obs for b in batches]),
            reward_dense=np.concatenate([b.reward_dense for b in batches]),
            reward_sparse=np.concatenate([b.reward_sparse for b in batches]),
            terminated=np.concatenate([b.terminated for b in batches]),
            truncated=np.concatenate([b.truncated for b in batches]),
            info={key: np.concatenate([b.info[key] for b in batches]) for key in batches[0].info},
        )


class BatchedEnv(Protocol):
    """N environments stepped in lockstep, with auto-reset (see the module docstring).

    An env used for resumable training must be deterministic given `reset(seed)` and the
    sequence of actions that follows.
    """

    @property
    def num_envs(self) -> int:
        """N, the number of environments."""
        ...

    @property
    def policy_obs_dim(self) -> int:
        """P, the size of one policy observation."""
        ...

    @property
    def critic_obs_dim(self) -> int:
        """C, the size of one critic observation."""
        ...

    @property
    def action_dim(self) -> int:
        """A, the size of one action."""
        ...

    def reset(self, seed: int) -> StepBatch:
        """Starts a new episode in every environment, seeding all randomness from `seed`."""
        ...

    def step(self, actions: np.ndarray) -> StepBatch:
        """Applies `actions` (N, A) float32, auto-resetting environments that end."""
        ...


BatchedEnvFactory = Callable[[int, int], BatchedEnv]
"""Builds one worker's env from (worker_index, seed); must be picklable (module-level)."""


class WorkerError(RuntimeError):
    """An exception raised in a `SubprocessBatchedEnv` worker; the message holds its traceback."""


def _worker_main(
    connection: multiprocessing.connection.Connection,
    env_factory: BatchedEnvFactory,
    worker_index: int,
    seed: int,
) -> None:
    """Serves one env over a pipe until told to close or the parent goes away."""
    # Ctrl-C reaches the whole process group; the parent alone decides how to shut down.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    end_with_parent()  # busy in a long rollout, the pipe tells it nothing
    from drake_dex.learning.rollout import make_collector

    try:
        env = env_factory(worker_index, seed)
        dims = (env.num_envs, env.policy_obs_dim, env.critic_obs_dim, env.action_dim)
        collector = make_collector(env, env_factory)
    except Exception:
        connection.send(("error", traceback.format_exc()))
        return
    connection.send(("ok", dims))
    while True:
        try:
            command, payload = connection.recv()
        except EOFError:
            # The parent died: its end of the pipe closed, so nobody will ever read from us.
            return
        if command == "close":
            return
        try:
            if command == "reset":
                result = collector.reset(payload)
            elif command == "step":
                result = collector.step(payload)
            elif command == "collect":
                result = collector.collect(*payload)
            else:
                method_name, args, kwargs = payload
                result = getattr(env, method_name)(*args, **kwargs)
            reply = ("ok", result)
        except Exception:
            reply = ("error", traceback.format_exc())
        try:
            connection.send(reply)
        except BrokenPipeError:
            return  # The parent died while this command ran.


class ConcatenatedWorkers:
    """What every multi-worker `BatchedEnv` shares: worker w's envs follow worker w - 1's,
    worker w is reset with a seed derived from (seed, w), and the workers' dimensions agree.
    Subclasses move the calls (processes and pipes, or Ray actors)."""

    _envs_per_worker: list[int]
    _policy_obs_dim: int
    _critic_obs_dim: int
    _action_dim: int

    def _adopt_dims(self, dims: list[tuple[int, int, int, int]]) -> None:
        """Checks and keeps the workers' (num_envs, policy_obs, critic_obs, action) sizes;
        on a mismatch, closes the workers and raises ValueError naming the worker."""
        for worker_index, worker_dims in enumerate(dims):
            if worker_dims[1:] != dims[0][1:]:
                self.close()
                raise ValueError(
                    f"worker {worker_index} has (policy_obs_dim, critic_obs_dim, action_dim) = "
                    f"{worker_dims[1:]}; worker 0 has {dims[0][1:]}"
                )
        self._envs_per_worker = [worker_dims[0] for worker_dims in dims]
        self._policy_obs_dim, self._critic_obs_dim, self._action_dim = dims[0][1:]

    @property
    def num_envs(self) -> int:
        """N, the total over all workers."""
        return sum(self._envs_per_worker)

    @property
    def policy_obs_dim(self) -> int:
        """P, the size of one policy observation."""
        return self._policy_obs_dim

    @property
    def critic_obs_dim(self) -> int:
        """C, the size of one critic observation."""
        return self._critic_obs_dim

    @property
    def action_dim(self) -> int:
        """A, the size of one action."""
        return self._action_dim

    def _worker_seeds(self, seed: int) -> list[int]:
        """Worker w's reset seed for the batch seed `seed`."""
        return [
            int(np.random.SeedSequence([seed, w]).generate_state(1)[0])
            for w in range(len(self._envs_per_worker))
        ]

    def call_each(self, method_name: str, args_per_worker: Sequence[tuple]) -> list[Any]:
        """Worker w calls `method_name(*args_per_worker[w])` on its env, e.g. to restore
        each worker's own state; the results in worker order."""
        if len(args_per_worker) != len(self._envs_per_worker):
            raise ValueError(
                f"{len(args_per_worker)} argument tuples for {len(self._envs_per_worker)} workers"
            )
        return self._each_worker("call", [(method_name, tuple(a), {}) for a in args_per_worker])

    def _split_actions(self, actions: np.ndarray) -> list[np.ndarray]:
        """Each worker's rows of `actions` (N, A); ValueError on a wrong shape."""
        expected_shape = (self.num_envs, self.action_dim)
        if actions.shape != expected_shape:
            raise ValueError(f"actions have shape {actions.shape}; expected {expected_shape}")
        bounds = np.cumsum([0, *self._envs_per_worker])
        return [actions[bounds[w] : bounds[w + 1]] for w in range(len(self._envs_per_worker))]

    def collect(
        self,
        actor: Any,
        num_steps: int,
        seed: int,
        noise_correlation: float = 0.0,
        action_bound: float = 1.0,
    ) -> Any:
        """A rollout of `num_steps` steps collected inside the workers (see
        `drake_dex.learning.rollout`): worker w samples from a copy of `actor` with noise
        seeded by the seed derived from (seed, w), as its reset seed is.

        Returns:
            The workers' `RolloutInfo`s side by side, in worker order.
        """
        from drake_dex.learning.rollout import RolloutInfo

        requests = [
            (actor, num_steps, worker_seed, noise_correlation, action_bound)
            for worker_seed in self._worker_seeds(seed)
        ]
        return RolloutInfo.concatenate(self._each_worker("collect", requests))

    def _each_worker(self, command: str, payloads: list[Any]) -> list[Any]:
        """Worker w runs `command` with `payloads[w]`; the replies in worker order."""
        raise NotImplementedError

    def close(self) -> None:
        raise NotImplementedError


class SubprocessBatchedEnv(ConcatenatedWorkers):
    """A `BatchedEnv` that runs one `BatchedEnv` per worker process and concatenates them.

    Worker w builds its env with `env_factory(w, seed)`; with 2 workers of 4 environments each,
    envs 0-3 belong to worker 0 and 4-7 to worker 1. Workers are started with "forkserver" or
    "spawn" (never "fork": Drake and torch hold threads), are daemonic, and exit on their own
    when the parent dies (their pipe closes). An exception inside a worker is re-raised in the
    parent as `WorkerError` carrying the worker's traceback; the worker stays usable.

    Use as a context manager, or call `close()`.
    """

    def __init__(
        self,
        env_factory: BatchedEnvFactory,
        num_workers: int,
        *,
        seed: int = 0,
        start_method: str = "forkserver",
    ) -> None:
        """Starts the workers and waits until each has built its env.

        Args:
            env_factory: Picklable `(worker_index, seed) -> BatchedEnv`.
            num_workers: Number of worker processes, at least 1.
            seed: Passed to every factory call (the factory combines it with worker_index).
            start_method: "forkserver" or "spawn".
        """
        if num_workers < 1:
            raise ValueError(f"num_workers must be at least 1; got {num_workers}")
        if start_method not in ("forkserver", "spawn"):
            raise ValueError(f"start_method {start_method!r} is not one of: forkserver, spawn")
        context = (
            forkserver_context()
            if start_method == "forkserver"
            else multiprocessing.get_context(start_method)
        )
        self._connections: list[multiprocessing.connection.Connection] = []
        self._processes: list[multiprocessing.process.BaseProcess] = []
        self._closed = False
        try:
            for worker_index in range(num_workers):
                parent_end, child_end = context.Pipe()
                process = context.Process(
                    target=_worker_main,
                    args=(child_end, env_factory, worker_index, seed),
                    name=f"batched_env_worker_{worker_index}",
                    daemon=True,
                )
                self._connections.append(parent_end)
                process.start()
                self._processes.append(process)
                # Only the worker may hold its end, so it sees EOF when the parent dies.
                child_end.close()
            dims = self._receive_all()
        except BaseException:
            self.close()
            raise
        self._adopt_dims(dims)

    def reset(self, seed: int) -> StepBatch:
        """Resets every worker; worker w is reset with a seed derived from (seed, w).

        Args:
            seed: The batch seed.

        Returns:
            The concatenated first observations.
        """
        for connection, worker_seed in zip(
            self._connections, self._worker_seeds(seed), strict=True
        ):
            self._send(connection, ("reset", worker_seed))
        return StepBatch.concatenate(self._receive_all())

    def step(self, actions: np.ndarray) -> StepBatch:
        """Steps every worker with its slice of `actions` (N, A).

        Args:
            actions: One row per env, in the workers' order.

        Returns:
            The concatenated batch.
        """
        for connection, rows in zip(self._connections, self._split_actions(actions), strict=True):
            self._send(connection, ("step", rows))
        return StepBatch.concatenate(self._receive_all())

    def call(self, method_name: str, *args: Any, **kwargs: Any) -> list[Any]:
        """Calls `method_name(*args, **kwargs)` on every worker's env, e.g. to send new weights.

        Args:
            method_name: A method of the workers' envs.
            *args: Positional arguments (picklable).
            **kwargs: Keyword arguments (picklable).

        Returns:
            The workers' return values, in worker order.
        """
        for connection in self._connections:
            self._send(connection, ("call", (method_name, args, kwargs)))
        return self._receive_all()

    def _each_worker(self, command: str, payloads: list[Any]) -> list[Any]:
        for connection, payload in zip(self._connections, payloads, strict=True):
            self._send(connection, (command, payload))
        return self._receive_all()

    def close(self) -> None:
        """Stops all workers (idempotent); a worker that does not exit in 5 s is terminated."""
        if self._closed:
            return
        self._closed = True
        for connection in self._connections:
            try:
                connection.send(("close", None))
            except (BrokenPipeError, OSError):
                pass  # The worker is already gone; join below reaps it.
        for process in self._processes:
            process.join(timeout=5.0)
            if process.is_alive():
                process.terminate()
                process.join()
        for connection in self._connections:
            connection.close()

    def __enter__(self) -> SubprocessBatchedEnv:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def _send(self, connection: multiprocessing.connection.Connection, message: tuple) -> None:
        if self._closed:
            raise RuntimeError("SubprocessBatchedEnv is closed")
        connection.send(message)

    def _receive_all(self) -> list[Any]:
        """Reads one reply from every worker (all of them, to keep the pipes in step)."""
        results = []
        errors = []
        for worker_index, (connection, process) in enumerate(
            zip(self._connections, self._processes, strict=True)
        ):
            try:
                status, payload = connection.recv()
            except EOFError:
                process.join(timeout=1.0)
                errors.append(
                    f"worker {worker_index} exited unexpectedly (exit code {process.exitcode})"
                )
                continue
            if status == "error":
                errors.append(f"worker {worker_index} raised:\n{payload}")
            else:
                results.append(payload)
        if errors:
            raise WorkerError("\n".join(errors))
        return results
