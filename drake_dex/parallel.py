"""Running independent tasks in worker processes, or on a Ray cluster with one flag.

`parallel_map(function, tasks, workers=2)` maps a picklable module-level function over tasks
in "forkserver" processes; `backend="ray"` sends the same calls to Ray tasks instead (a local
Ray instance, or the cluster at `ray_address` / the RAY_ADDRESS environment variable). Results
come back in task order, so a computation whose tasks are seeded by their own content gives
identical results on every backend and for any number of workers. A worker process that
dies (killed, out of memory, a crash) ends a map with a RuntimeError naming the tasks it
left unfinished.

Ray is an optional dependency: `pip install "drake-dex[ray]"`.
"""

import multiprocessing
import multiprocessing.connection
import os
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from typing import Any, TypeVar

from tqdm import tqdm

__all__ = [
    "BACKENDS",
    "end_with_parent",
    "forkserver_context",
    "import_ray",
    "init_ray",
    "parallel_map",
]

BACKENDS = ("processes", "ray")

FORKSERVER_PRELOAD = (
    "drake_dex.learning.train_inhand",
    "drake_dex.learning.reach_evaluation",
    "drake_dex.scoring.experiments",
    "drake_dex.planning.candidates",
)
"""What the forkserver imports once, before it forks any worker: Drake, torch, open3d and
the modules whose functions the workers run (several seconds of imports a worker)."""

Task = TypeVar("Task")
Result = TypeVar("Result")


def import_ray():
    """The `ray` module, or an ImportError that says how to install it."""
    try:
        import ray
    except ImportError as error:
        raise ImportError(
            'the Ray backend needs the optional extra: pip install "drake-dex[ray]"'
        ) from error
    return ray


def init_ray(address: str | None = None, num_cpus: int | None = None):
    """Connects to the Ray cluster at `address` (None: RAY_ADDRESS, else a local instance)."""
    ray = import_ray()
    if not ray.is_initialized():
        options: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
        if address:
            options["address"] = address
        elif num_cpus is not None:
            options["num_cpus"] = num_cpus
        ray.init(**options)
    return ray


def forkserver_context() -> multiprocessing.context.BaseContext:
    """The "forkserver" context, its server preloading `FORKSERVER_PRELOAD`: each worker it
    forks starts with those modules imported instead of importing them itself. (The preload
    takes effect when this process first starts its forkserver. The server has only imported
    them, never run Drake or torch; its only threads are numpy's and scipy's OpenBLAS pools,
    which OpenBLAS shuts down before a fork and starts again when next needed.)"""
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(list(FORKSERVER_PRELOAD))
    return context


def end_with_parent() -> None:
    """Starts a thread that ends this worker process as soon as the process that started it
    exits, so that a worker busy in a long task does not outlive a killed run (with the
    forkserver nothing else tells it; `PR_SET_PDEATHSIG` would watch the forkserver)."""
    parent = multiprocessing.parent_process()

    def wait_then_exit() -> None:
        multiprocessing.connection.wait([parent.sentinel])
        os._exit(1)

    if parent is not None:
        threading.Thread(target=wait_then_exit, name="end_with_parent", daemon=True).start()


def parallel_map(
    function: Callable[[Task], Result],
    tasks: Sequence[Task],
    *,
    workers: int = 2,
    backend: str = "processes",
    ray_address: str | None = None,
    description: str = "tasks",
    progress: bool = True,
    on_result: Callable[[int, Result], None] | None = None,
) -> list[Result]:
    """`[function(task) for task in tasks]`, computed in parallel, in task order.

    Args:
        function: A module-level (picklable) function.
        tasks: Picklable arguments, one call each.
        workers: Processes for the "processes" backend (1 runs in this process); for "ray",
            the CPUs of a local instance (a cluster uses what it has).
        backend: "processes" or "ray".
        ray_address: Cluster address for "ray" (None: RAY_ADDRESS or a local instance).
        description: Progress-bar label.
        progress: Show a tqdm bar over finished tasks.
        on_result: Called in this process as `on_result(index, result)` as each task
            finishes (in the order they finish), e.g. to keep finished work.

    Returns:
        The results, in the order of `tasks`.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend {backend!r} unknown; use one of: {', '.join(BACKENDS)}")
    if workers < 1:
        raise ValueError(f"workers must be at least 1; got {workers}")
    bar = tqdm(total=len(tasks), desc=description, disable=not progress)
    results: list[Any] = [None] * len(tasks)

    def finished(index: int, result: Result) -> None:
        results[index] = result
        if on_result is not None:
            on_result(index, result)
        bar.update(1)

    try:
        if backend == "ray":
            _ray_map(function, tasks, workers, ray_address, finished)
        elif workers == 1 or len(tasks) <= 1:
            for index, task in enumerate(tasks):
                finished(index, function(task))
        else:
            _process_map(function, tasks, min(workers, len(tasks)), finished)
        return results
    finally:
        bar.close()


def _process_map(
    function: Callable[[Task], Result],
    tasks: Sequence[Task],
    workers: int,
    finished: Callable[[int, Result], None],
) -> None:
    """The "processes" backend. A worker that dies (killed, out of memory, a crash in Drake)
    ends the map with a RuntimeError naming the tasks left unfinished, every finished task
    reported first, rather than a wait for ever (what `multiprocessing.Pool` does); a task's
    error, or an interrupt, ends the other workers' tasks at once."""
    executor = ProcessPoolExecutor(
        workers, mp_context=forkserver_context(), initializer=end_with_parent
    )
    futures = {executor.submit(function, task): index for index, task in enumerate(tasks)}
    unfinished: list[int] = []
    try:
        for future in as_completed(futures):
            if isinstance(future.exception(), BrokenProcessPool):
                unfinished.append(futures[future])  # a broken pool fails all it had not done
            else:
                finished(futures[future], future.result())
    except BaseException:
        # Python 3.14's `terminate_workers`: the running tasks' workers end now, not with them.
        processes = list((executor._processes or {}).values())
        executor.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            process.terminate()
        raise
    executor.shutdown(wait=True)  # the workers exit cleanly (no leaked semaphores)
    if unfinished:
        raise RuntimeError(
            "a worker process died (killed, out of memory or crashed) with tasks "
            f"{sorted(unfinished)} of {len(tasks)} unfinished"
        )


def _ray_map(
    function, tasks, workers: int, address: str | None, finished: Callable[[int, Any], None]
) -> None:
    ray = init_ray(address, num_cpus=workers)
    remote = ray.remote(num_cpus=1)(function)
    pending = [remote.remote(task) for task in tasks]
    index = {ref: i for i, ref in enumerate(pending)}
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        for ref in done:
            finished(index[ref], ray.get(ref))
