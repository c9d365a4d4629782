"""parallel_map: order, backends, bad arguments, and workers that end with a killed parent."""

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
    script = textwrap.dedent(
        """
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
    )
    parent = subprocess.run(
        [sys.executable, "-c", script, str(Path(__file__).parent), str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=25,
    )
    assert parent.returncode == -signal.SIGKILL, parent.stderr
    worker_ids = [int(path.name) for path in tmp_path.iterdir()]
    assert len(worker_ids) == 2
    assert processes_end(worker_ids, 10.0)
