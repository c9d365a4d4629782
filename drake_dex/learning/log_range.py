"""Ranges the env draws log-uniformly (scale factors on the gains and the contact stiffness):
a draw, values spread over one, and its middle, so that the env, the planner's model and the
tracker read such a range the same way."""

from collections.abc import Sequence

import numpy as np


def log_uniform(rng: np.random.Generator, bounds: Sequence[float]) -> float:
    """A draw from the range `bounds` = [low, high] (0 < low), log-uniform: how the env
    draws its scale factors (gains, contact stiffness)."""
    return float(np.exp(rng.uniform(*np.log(bounds))))


def log_spaced(bounds: Sequence[float], num: int) -> np.ndarray:
    """`num` values spread log-evenly over the range `bounds`, its ends included."""
    return np.exp(np.linspace(*np.log(bounds), num))


def log_middle(bounds: Sequence[float]) -> float:
    """The middle of the log-uniform range `bounds` (its geometric mean)."""
    return float(np.sqrt(np.prod(bounds)))
