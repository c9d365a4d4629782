"""The env's log-uniform ranges: draws, spreads and middles agree with each other."""

import numpy as np
import pytest

from drake_dex.learning.log_range import log_middle, log_spaced, log_uniform


def test_log_spaced_has_the_ends_and_the_geometric_middle():
    np.testing.assert_allclose(log_spaced([0.5, 2.0], 3), [0.5, 1.0, 2.0])
    assert log_middle([0.5, 2.0]) == pytest.approx(1.0)
    assert log_middle([0.8, 1.25]) == pytest.approx(1.0)
    assert log_middle([2.0, 8.0]) == pytest.approx(log_spaced([2.0, 8.0], 5)[2])


def test_log_uniform_is_uniform_in_the_log():
    rng = np.random.default_rng(0)
    draws = np.array([log_uniform(rng, [0.5, 2.0]) for _ in range(4000)])
    assert draws.min() >= 0.5 and draws.max() <= 2.0
    # Half the draws below the middle, and a quarter in each quarter of the log range
    # (a linear-uniform draw would put 1/3 below 1 and 1/6 below 0.707).
    assert np.mean(draws < 1.0) == pytest.approx(0.5, abs=0.03)
    assert np.mean(draws < 2.0**-0.5) == pytest.approx(0.25, abs=0.03)
