"""parallel_map: order, backends, bad arguments, workers that end with a killed parent, and a
dead worker or a failed task ending the map at once."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from drake_dex.parallel import parallel_map


def square_and_pid(x: int) -> int:
    return x * x


def record_pid_and_sleep(folder: str) -> None:
    """A task that writes its worker's process id, then sleeps for half a minute."""
    (Path(folder) / str(os.getpid())).touch()
    time.sleep(30.0)


def square_or_die(x: int) -> int:
    """x * x, or, for a negative x, the worker killed (as the out-of-memory killer would)."""
    if x < 0:
        os.kill(os.getpid(), signal.SIGKILL)
    return x * x


def sleep_or_fail(task: tuple[str, str]) -> None:
    """("sleep", folder): `record_pid_and_sleep`; ("fail", folder): a ValueError once the
    other task's worker has written its process id."""
    action, folder = task
    if action == "sleep":
        return record_pid_and_sleep(folder)
    while not any(Path(folder).iterdir()):
        time.sleep(0.05)
    raise ValueError("this task failed")


def run_script(script: str, *args: str) -> subprocess.CompletedProcess:
    """`script` in a fresh Python with this folder importable; a hang fails after 25 s."""
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(script), str(Path(__file__).parent), *args],
        capture_output=True,
        text=True,
        timeout=25,
    )


def test_results_come_back_in_task_order_on_every_backend() -> None:
    tasks = list(range(7))
    expected = [x * x for x in tasks]
    assert parallel_map(square_and_pid, tasks, workers=1, progress=False) == expected
    assert parallel_map(square_and_pid, tasks, workers=2, progress=False) == expected
    ray = pytest.importorskip("ray")
    # Ray workers cannot import test modules: send this one's functions by value.
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    assert parallel_map(square_and_pid, tasks, workers=2, backend="ray", progress=False) == expected


def test_bad_arguments_are_named() -> None:
    with pytest.raises(ValueError, match="backend 'dask' unknown"):
        parallel_map(square_and_pid, [1], backend="dask")
    with pytest.raises(ValueError, match="workers must be at least 1; got 0"):
        parallel_map(square_and_pid, [1], workers=0)


def test_each_result_is_reported_once_with_its_task_index() -> None:
    for workers in (1, 2):
        reported: dict[int, int] = {}
        results = parallel_map(
            square_and_pid,
            [3, 1, 2],
            workers=workers,
            progress=False,
            on_result=reported.__setitem__,
        )
        assert results == [9, 1, 4] and reported == {0: 9, 1: 1, 2: 4}


def test_busy_workers_end_when_the_parent_is_killed(tmp_path, processes_end) -> None:
    # The parent dies by SIGKILL while both workers sleep in their tasks; without their
    # threads waiting on its sentinel they would sleep on and hold its output open.
    script = """
        import os, signal, sys, threading, time
        from pathlib import Path
        sys.path.insert(0, sys.argv[1])
        from test_parallel import record_pid_and_sleep
        from drake_dex.parallel import parallel_map
        folder = sys.argv[2]
        threading.Thread(
            target=parallel_map,
            args=(record_pid_and_sleep, [folder, folder]),
            kwargs={"workers": 2, "progress": False},
            daemon=True,
        ).start()
        while len(list(Path(folder).iterdir())) < 2:
            time.sleep(0.05)
        os.kill(os.getpid(), signal.SIGKILL)
        """
    parent = run_script(script, str(tmp_path))
    assert parent.returncode == -signal.SIGKILL, parent.stderr
    worker_ids = [int(path.name) for path in tmp_path.iterdir()]
    assert len(worker_ids) == 2
    assert processes_end(worker_ids, 10.0)


def test_a_worker_that_dies_ends_the_map_with_an_error_naming_the_unfinished_tasks() -> None:
    # multiprocessing.Pool would wait for the killed worker's task for ever.
    script = """
        import json, sys
        sys.path.insert(0, sys.argv[1])
        from test_parallel import square_or_die
        from drake_dex.parallel import parallel_map
        reported = {}
        try:
            parallel_map(square_or_die, [1, 2, -1, 3, 4], workers=2, progress=False,
                         on_result=reported.__setitem__)
        except RuntimeError as error:
            print(json.dumps({"error": str(error), "reported": reported}))
        """
    child = run_script(script)
    assert child.returncode == 0, child.stderr
    out = json.loads(child.stdout)
    assert "a worker process died" in out["error"] and "of 5 unfinished" in out["error"]
    unfinished = json.loads(out["error"].split("tasks ")[1].split(" of")[0])
    reported = {int(index): value for index, value in out["reported"].items()}
    assert 2 in unfinished and sorted(unfinished + list(reported)) == [0, 1, 2, 3, 4]
    assert all(value == [1, 2, -1, 3, 4][index] ** 2 for index, value in reported.items())


def test_a_tasks_error_ends_the_other_workers_tasks_at_once(tmp_path, processes_end) -> None:
    # The other worker sleeps 30 s in its task; the map's error must not wait for it, nor
    # must the process's exit.
    script = """
        import sys
        sys.path.insert(0, sys.argv[1])
        from test_parallel import sleep_or_fail
        from drake_dex.parallel import parallel_map
        folder = sys.argv[2]
        try:
            parallel_map(sleep_or_fail, [("sleep", folder), ("fail", folder)], workers=2,
                         progress=False)
        except ValueError as error:
            print(error)
        """
    child = run_script(script, str(tmp_path))
    assert child.returncode == 0 and child.stdout.strip() == "this task failed", child.stderr
    worker_ids = [int(path.name) for path in tmp_path.iterdir()]
    assert len(worker_ids) == 1 and processes_end(worker_ids, 10.0)
