"""parallel_map: order, backends and bad arguments."""

import sys

import pytest

from drake_dex.parallel import parallel_map


def square_and_pid(x: int) -> int:
    return x * x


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
