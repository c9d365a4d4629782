"""Rotations and THE observation builder: round trips and closed-form values."""

import numpy as np
import pytest

from drake_dex.geometry import (
    from_6d,
    octahedral_group,
    rotation_angle,
    rotation_distance,
    rotations_at_angles,
    rotations_within,
    to_6d,
    uniform_rotations,
)
from drake_dex.objects import get_object
from drake_dex.observation import (
    CRITIC_OBS_DIM,
    POLICY_OBS_DIM,
    SLICES,
    ShapeEncoder,
    critic_observation,
    policy_observation,
    shape_grid_H,
)


def test_6d_round_trip_and_angles():
    R = uniform_rotations(np.random.default_rng(0), 100)
    np.testing.assert_allclose(from_6d(to_6d(R)), R, atol=1e-12)
    Rz = np.array([[np.cos(0.3), -np.sin(0.3), 0], [np.sin(0.3), np.cos(0.3), 0], [0, 0, 1]])
    assert rotation_angle(Rz) == pytest.approx(0.3)
    assert rotation_distance(R, R @ Rz).max() == pytest.approx(0.3)


def test_rotations_within_respect_the_bound_and_are_uniform_at_pi():
    rng = np.random.default_rng(1)
    center = uniform_rotations(rng, 4000)
    R = rotations_within(rng, center, 0.5)
    assert rotation_distance(center, R).max() <= 0.5 + 1e-9
    # Uniform SO(3): the mean rotation angle is pi/2 + 2/pi.
    R = rotations_within(rng, center, np.pi)
    assert rotation_distance(center, R).mean() == pytest.approx(np.pi / 2 + 2 / np.pi, abs=0.03)


def test_rotations_within_a_band_respect_both_bounds_and_keep_the_uniform_density():
    rng = np.random.default_rng(2)
    center = uniform_rotations(rng, 4000)
    angles = rotation_distance(center, rotations_within(rng, center, 0.8, 0.4))
    assert angles.min() >= 0.4 - 1e-9 and angles.max() <= 0.8 + 1e-9
    # The angle CDF restricted to the band: P(angle <= 0.6) = (F(0.6) - F(0.4)) / (F(0.8) -
    # F(0.4)) with F(t) = t - sin t.
    cdf = {t: t - np.sin(t) for t in (0.4, 0.6, 0.8)}
    expected = (cdf[0.6] - cdf[0.4]) / (cdf[0.8] - cdf[0.4])
    assert np.mean(angles <= 0.6) == pytest.approx(expected, abs=0.03)
    # A zero lower bound draws exactly what the one-sided form draws.
    a = rotations_within(np.random.default_rng(5), center[:10], 0.8)
    b = rotations_within(np.random.default_rng(5), center[:10], 0.8, 0.0)
    np.testing.assert_array_equal(a, b)


def test_octahedral_group_has_24_rotations():
    G = octahedral_group()
    assert G.shape == (24, 3, 3)
    assert len({tuple(np.round(g, 6).ravel()) for g in G}) == 24


def test_shape_encoding_of_a_box_is_exact_and_moves_with_the_object():
    encoder = ShapeEncoder(get_object("cube"), num_surface_points=20000)
    X = np.eye(4)[None].copy()
    X[0, :3, 3] = [0.0, 0.0, 0.2]
    v = encoder.encode(X).reshape(64, 3)
    grid = shape_grid_H()
    # Closest point of a 6 cm cube centred at (0, 0, 0.2): clamp each grid point to the box.
    closest = np.clip(grid, [-0.03, -0.03, 0.17], [0.03, 0.03, 0.23])
    outside = np.any(np.abs(grid - [0, 0, 0.2]) > 0.03, axis=1)
    # Distances to a sampled surface are accurate to second order in the sample spacing.
    np.testing.assert_allclose(
        np.linalg.norm(v[outside], axis=1),
        np.linalg.norm((closest - grid)[outside], axis=1),
        atol=1e-3,
    )
    # Moving the object moves the surface points with it: same vectors from moved points.
    X2 = X.copy()
    X2[0, :3, 3] += [0.01, 0, 0]
    v2 = encoder.encode(X2).reshape(64, 3)
    assert np.abs(v2 - v).max() > 5e-3


def test_observation_layout():
    n = 3
    z = np.random.default_rng(0).normal(size=(n, 6, 24))
    X = np.tile(np.eye(4), (n, 1, 1))
    R_HG = uniform_rotations(np.random.default_rng(2), n)
    obs = policy_observation(z, X, R_HG, np.zeros((n, 2)), np.zeros((n, 192)))
    assert obs.shape == (n, POLICY_OBS_DIM) == (n, 353)
    # The goal piece is R_OG = R_HO^T R_HG = R_HG for an identity object orientation.
    np.testing.assert_allclose(obs[:, SLICES.goal], to_6d(R_HG), atol=1e-6)
    # Joint piece: (q, q_d - q) per sample.
    np.testing.assert_allclose(obs[:, :12], z[:, 0, :12], atol=1e-6)
    np.testing.assert_allclose(obs[:, 12:24], z[:, 0, 12:] - z[:, 0, :12], atol=1e-6)
    critic = critic_observation(obs, X, R_HG, np.zeros((n, 6)))
    assert critic.shape == (n, CRITIC_OBS_DIM)


def test_rotations_at_angles_are_exactly_that_far_from_their_centers():
    rng = np.random.default_rng(0)
    centers = uniform_rotations(rng, 5)
    angles = np.array([0.0, 0.3, 1.0, 2.0, 3.1])
    R = rotations_at_angles(rng, centers, angles)
    np.testing.assert_allclose(rotation_distance(centers, R), angles, atol=1e-9)
