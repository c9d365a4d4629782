"""Tests of the grasp quality metrics against closed forms, LPs and physical invariances."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw

from drake_dex.planning.grasp_quality import (
    DirectionSearch,
    GraspContacts,
    default_wrench_directions,
    ferrari_canny_l1,
    ferrari_canny_linf,
    ferrari_canny_linf_exact,
    friction_cone_edges,
    grasp_matrix_rows,
    measure_quality_throughput,
    perturb_contacts_rigidly,
    robust_quality,
    torque_budget_quality,
    torque_budget_quality_batch,
    torque_budget_quality_lp,
    torque_budget_support,
    torque_budget_support_lp,
)

ORIGIN = np.zeros(3)


def box_contacts(s: float) -> tuple[np.ndarray, np.ndarray]:
    """12 frictionless contacts on the cube [-1, 1]^3, two per face, offset by +-s.

    Faces +-x are touched at z = +-s, faces +-y at x = +-s, faces +-z at y = +-s. Each pair
    gives wrenches [force; torque] that live in one plane: (f_x, tau_y), (f_y, tau_z) and
    (f_z, tau_x) each get the four generators (+-1, +-s), so the wrench space splits into three
    orthogonal planes and every epsilon has a closed form.
    """
    p, n = [], []
    for axis, offset_axis in [(0, 2), (1, 0), (2, 1)]:
        for side in (1.0, -1.0):
            for offset in (s, -s):
                point, normal = np.zeros(3), np.zeros(3)
                point[axis], point[offset_axis] = side, offset
                normal[axis] = -side  # Inward: the finger pushes into the face.
                p.append(point)
                n.append(normal)
    return np.array(p), np.array(n)


def cartesian_fingers(p: np.ndarray, n: np.ndarray, tau: float) -> GraspContacts:
    """One contact per finger, each finger a 3-DoF Cartesian stage (J = I, limits tau)."""
    return GraspContacts(
        p_O=p,
        n_O=n,
        finger_index=np.arange(len(p)),
        J=tuple(np.eye(3) for _ in p),
        tau_max=tuple(np.full(3, tau) for _ in p),
    )


def random_grasp(
    rng: np.random.Generator, finger_index=(0, 1, 2, 3), joints: int = 3, radius: float = 0.04
) -> GraspContacts:
    """Contacts on a sphere, normals within about 20 degrees of radial, random Jacobians."""
    num_contacts = len(finger_index)
    u = rng.standard_normal((num_contacts, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    n = -u + 0.35 * rng.standard_normal((num_contacts, 3))
    num_fingers = max(finger_index) + 1
    return GraspContacts(
        p_O=radius * u,
        n_O=n / np.linalg.norm(n, axis=1, keepdims=True),
        finger_index=np.array(finger_index),
        J=tuple(0.05 * rng.standard_normal((num_contacts, 3, joints))),
        tau_max=tuple(np.ones((num_fingers, joints))),
        t_O=rng.standard_normal((num_contacts, 3)),
    )


def random_force_closure_grasps(rng: np.random.Generator, count: int, **kwargs) -> list:
    grasps = []
    while len(grasps) < count:
        grasp = random_grasp(rng, **kwargs)
        if ferrari_canny_l1(grasp.p_O, grasp.n_O, 0.5, 0.04, ORIGIN) > 0:
            grasps.append(grasp)
    return grasps


def test_friction_cone_edges_geometry():
    # Each edge has unit normal component and tangential magnitude mu (the cone half-angle is
    # atan(mu)); edge 0 leans towards the tangent reference.
    n = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    t = np.array([[1.0, 0.0, 0.3], [0.0, 0.0, 1.0]])
    edges = friction_cone_edges(n, 0.4, num_edges=6, t=t)
    assert edges.shape == (2, 6, 3)
    normal_part = np.einsum("ckx,cx->ck", edges, n)
    np.testing.assert_allclose(normal_part, 1.0, atol=1e-12)
    tangential = edges - normal_part[..., None] * n[:, None]
    np.testing.assert_allclose(np.linalg.norm(tangential, axis=-1), 0.4, atol=1e-12)
    np.testing.assert_allclose(tangential[0, 0], [0.4, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(tangential[1, 0], [0.0, 0.0, 0.4], atol=1e-12)


def test_grasp_matrix_rows_map_force_to_scaled_wrench():
    # w = [f; (p - c) x f / L]: the torque about the reference point divided by L.
    rng = np.random.default_rng(0)
    p, c, f = rng.standard_normal((5, 3)), rng.standard_normal(3), rng.standard_normal((5, 3))
    G = grasp_matrix_rows(p, c, 0.2)
    w = np.einsum("cwx,cx->cw", G, f)
    np.testing.assert_allclose(w[:, :3], f, atol=1e-12)
    np.testing.assert_allclose(w[:, 3:], np.cross(p - c, f) / 0.2, atol=1e-12)


def test_box_closed_form_values():
    # Frictionless box contacts (see box_contacts), L = 1, s = 0.5.
    # L1: conv of the generators is the direct sum of three rectangles [-1, 1] x [-s, s], with
    #   h(d) = max_p(|u_p| + s|v_p|) >= s max_p |d_p| >= s / sqrt(3); equality for a pure
    #   torque along (1, 1, 1) / sqrt(3). So epsilon_1 = s / sqrt(3).
    # L-inf: a zonotope, h(d) = sum_p (|u_p + s v_p| + |u_p - s v_p|) = 2 sum_p max(|u_p|, s|v_p|)
    #   and max(|u|, s|v|) >= s / sqrt(1 + s^2) |(u, v)|, tight at (u, v) ~ (s, 1): a force
    #   along x plus a torque about y. So epsilon_inf = 2 s / sqrt(1 + s^2).
    # Torque budget with J = I and limits tau: each finger pushes 0..tau along its normal, so
    #   W is tau times the L-inf zonotope and epsilon = 2 s tau / sqrt(1 + s^2).
    s, tau = 0.5, 2.0
    p, n = box_contacts(s)
    assert ferrari_canny_l1(p, n, 0.0, 1.0, ORIGIN) == pytest.approx(s / np.sqrt(3), rel=1e-9)
    linf = 2 * s / np.sqrt(1 + s**2)
    assert ferrari_canny_linf_exact(p, n, 0.0, 1.0, ORIGIN) == pytest.approx(linf, rel=1e-9)
    # The search starts at an axis direction (a pure torque, h = 2 s), a saddle of h on the
    # sphere; ray shooting must still reach the facet normal (s, 1) / sqrt(1 + s^2).
    assert ferrari_canny_linf(p, n, 0.0, 1.0, ORIGIN) == pytest.approx(linf, rel=1e-7)
    grasp = cartesian_fingers(p, n, tau)
    assert torque_budget_quality(grasp, 0.0, 1.0, ORIGIN) == pytest.approx(tau * linf, rel=1e-7)
    assert torque_budget_quality_lp(grasp, 0.0, 1.0, ORIGIN) == pytest.approx(tau * linf, rel=1e-7)


def test_not_force_closure_is_exactly_zero():
    # (a) Four contacts on the lower cap of a sphere, pushing up: every cone edge has an
    # upward component (n_z >= 0.5 > mu), so no contact force can resist a wrench that lifts
    # the object; the origin lies on the boundary of W.
    rng = np.random.default_rng(1)
    u = rng.standard_normal((4, 3))
    u[:, 2] = -np.abs(u[:, 2]) - 1.0
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    assert np.all(-u[:, 2] >= 0.5)
    one_sided = (u, -u, 0.2)
    # (b) Two antipodal frictionless contacts only squeeze along x: W is a segment.
    antipodal = (np.array([[1.0, 0, 0], [-1.0, 0, 0]]), np.array([[-1.0, 0, 0], [1.0, 0, 0]]), 0.0)
    for p, n, mu in (one_sided, antipodal):
        assert ferrari_canny_l1(p, n, mu, 1.0, ORIGIN) == 0.0
        assert ferrari_canny_linf(p, n, mu, 1.0, ORIGIN) == 0.0
        assert ferrari_canny_linf_exact(p, n, mu, 1.0, ORIGIN, num_edges=4) == 0.0
        grasp = GraspContacts(
            p_O=p,
            n_O=n,
            finger_index=np.arange(len(p)),
            J=tuple(0.05 * rng.standard_normal((len(p), 3, 3))),
            tau_max=tuple(np.ones((len(p), 3))),
        )
        assert torque_budget_quality(grasp, mu, 1.0, ORIGIN) == 0.0
        assert torque_budget_quality_lp(grasp, mu, 1.0, ORIGIN) == 0.0


def test_linf_search_is_an_upper_bound_that_usually_is_exact():
    # Every evaluated direction d gives h(d) >= epsilon, so the searched value can only be at
    # or above the exact enumeration; on these seeded force-closure grasps it lands on the
    # exact facet in all but a few cases.
    rng = np.random.default_rng(2)
    searched, exact = [], []
    while len(exact) < 8:
        g = random_grasp(rng)
        if ferrari_canny_l1(g.p_O, g.n_O, 0.5, 0.04, ORIGIN, num_edges=4) > 0:
            searched.append(ferrari_canny_linf(g.p_O, g.n_O, 0.5, 0.04, ORIGIN, num_edges=4))
            exact.append(ferrari_canny_linf_exact(g.p_O, g.n_O, 0.5, 0.04, ORIGIN, num_edges=4))
    searched, exact = np.array(searched), np.array(exact)
    assert np.all(exact > 0)
    assert np.all(searched >= exact * (1 - 1e-9))
    assert np.mean(np.isclose(searched, exact, rtol=1e-7)) >= 0.75


def test_torque_budget_grows_with_friction_and_scales_with_torque_limits():
    # Nested friction cones (same tangents, larger mu) enlarge every finger's force polytope,
    # so the wrench that breaks the grasp can only grow; doubling all joint torque limits
    # doubles every admissible force, so W and its inscribed ball double exactly.
    grasp = random_force_closure_grasps(np.random.default_rng(3), 1)[0]
    low = torque_budget_quality(grasp, 0.5, 0.04, ORIGIN)
    high = torque_budget_quality(grasp, 0.8, 0.04, ORIGIN)
    assert 0 < low < high
    doubled = GraspContacts(
        p_O=grasp.p_O,
        n_O=grasp.n_O,
        finger_index=grasp.finger_index,
        J=grasp.J,
        tau_max=tuple(2 * t for t in grasp.tau_max),
        t_O=grasp.t_O,
    )
    assert torque_budget_quality(doubled, 0.8, 0.04, ORIGIN) == pytest.approx(2 * high, rel=1e-9)


def test_metrics_are_invariant_to_a_rigid_change_of_object_frame():
    # The metrics measure wrenches about the object's center, so re-expressing points,
    # normals, tangents, Jacobians and the center in another frame X_AO changes nothing:
    # forces and torques rotate together and keep their norms.
    grasp = random_force_closure_grasps(np.random.default_rng(4), 1)[0]
    center_O = np.array([0.003, -0.002, 0.001])
    X_AO = RigidTransform(RollPitchYaw(0.7, -1.1, 2.3), [0.2, -0.4, 0.9])
    R_AO = X_AO.rotation().matrix()
    moved = GraspContacts(
        p_O=(X_AO @ grasp.p_O.T).T,
        n_O=grasp.n_O @ R_AO.T,
        finger_index=grasp.finger_index,
        J=tuple(R_AO @ J for J in grasp.J),
        tau_max=grasp.tau_max,
        t_O=grasp.t_O @ R_AO.T,
    )
    center_A = X_AO @ center_O
    for args_O, args_A in [
        ((grasp.p_O, grasp.n_O), (moved.p_O, moved.n_O)),
    ]:
        assert ferrari_canny_l1(*args_O, 0.5, 0.04, center_O, t_O=grasp.t_O) == pytest.approx(
            ferrari_canny_l1(*args_A, 0.5, 0.04, center_A, t_O=moved.t_O), rel=1e-9
        )
        exact_O = ferrari_canny_linf_exact(*args_O, 0.5, 0.04, center_O, 4, grasp.t_O)
        exact_A = ferrari_canny_linf_exact(*args_A, 0.5, 0.04, center_A, 4, moved.t_O)
        assert exact_O > 0
        assert exact_O == pytest.approx(exact_A, rel=1e-9)
    quality_O = torque_budget_quality(grasp, 0.5, 0.04, center_O)
    assert quality_O > 0
    assert torque_budget_quality(moved, 0.5, 0.04, center_A) == pytest.approx(quality_O, rel=1e-7)


def test_lp_and_vertex_support_functions_agree():
    # The vertex enumeration (half-space cones, closed-form faces) and the LPs (edge weights,
    # Drake's Solve) describe the same wrench set, also where a finger can push without bound.
    rng = np.random.default_rng(5)
    directions = default_wrench_directions(40, seed=7)
    generic = random_grasp(rng)
    # A 2-joint finger whose joints cannot feel a push along the normal (J^T n = 0), like a
    # straight finger pushing along its length: the structure carries any such force.
    singular = random_grasp(rng, joints=2)
    n0 = singular.n_O[0]
    J0 = np.cross(n0, rng.standard_normal((2, 3))).T  # Columns orthogonal to n0.
    singular = GraspContacts(
        p_O=singular.p_O,
        n_O=singular.n_O,
        finger_index=singular.finger_index,
        J=(J0, *singular.J[1:]),
        tau_max=singular.tau_max,
    )
    # Two contacts on one rigid link with opposite normals (same Jacobian): the finger can
    # pinch with any force f, -f and zero joint torque.
    pinch = random_grasp(rng, finger_index=(0, 0, 1, 2, 3))
    pinch = GraspContacts(
        p_O=np.vstack([pinch.p_O[0], -pinch.p_O[0], pinch.p_O[2:]]),
        n_O=np.vstack([pinch.n_O[0], -pinch.n_O[0], pinch.n_O[2:]]),
        finger_index=pinch.finger_index,
        J=(pinch.J[0], pinch.J[0], *pinch.J[2:]),
        tau_max=pinch.tau_max,
    )
    for grasp, expect_unbounded in [(generic, False), (singular, True), (pinch, True)]:
        vertex = torque_budget_support(grasp, 0.5, 0.04, ORIGIN, directions)
        lp = torque_budget_support_lp(grasp, 0.5, 0.04, ORIGIN, directions)
        np.testing.assert_array_equal(np.isinf(vertex), np.isinf(lp))
        assert np.any(np.isinf(lp)) == expect_unbounded
        finite = np.isfinite(lp)
        np.testing.assert_allclose(vertex[finite], lp[finite], rtol=1e-9, atol=1e-9)


def test_lp_and_vectorised_qualities_agree():
    # Same coarse directions and starts; ray shots as exact simplex LPs (multipliers give the
    # facet normal) or as the batched interior-point method: the values must agree.
    rng = np.random.default_rng(6)
    grasps = random_force_closure_grasps(rng, 4)
    fast = torque_budget_quality_batch(grasps, 0.5, 0.04, ORIGIN)
    reference = [torque_budget_quality_lp(g, 0.5, 0.04, ORIGIN) for g in grasps]
    assert np.all(fast > 0)
    np.testing.assert_allclose(fast, reference, rtol=1e-6)
    multi = random_force_closure_grasps(rng, 1, finger_index=(0, 0, 1, 2, 3))[0]
    assert torque_budget_quality(multi, 0.5, 0.04, ORIGIN) == pytest.approx(
        torque_budget_quality_lp(multi, 0.5, 0.04, ORIGIN), rel=1e-6
    )


def test_batch_matches_single_evaluations():
    grasps = random_force_closure_grasps(np.random.default_rng(7), 3)
    batch = torque_budget_quality_batch(grasps, 0.5, 0.04, ORIGIN)
    singles = [torque_budget_quality(g, 0.5, 0.04, ORIGIN) for g in grasps]
    np.testing.assert_allclose(batch, singles, rtol=1e-9)


def test_robust_quality_is_the_quantile_over_sampled_pose_errors():
    # Perturbations have translations ~ N(0, sigma_p^2 I) and rotation vectors
    # ~ N(0, sigma_r^2 I); the result is the chosen quantile of the perturbed qualities.
    grasp = random_force_closure_grasps(np.random.default_rng(8), 1)[0]
    seen = []

    def contacts_fn(X_perturb: RigidTransform) -> GraspContacts:
        seen.append(X_perturb)
        return perturb_contacts_rigidly(grasp, X_perturb)

    sigma_p, sigma_r = 0.004, 0.1
    robust = robust_quality(
        contacts_fn,
        0.5,
        0.04,
        ORIGIN,
        sigma_position=sigma_p,
        sigma_rotation=sigma_r,
        num_samples=48,
        quantile=0.25,
        rng=np.random.default_rng(9),
    )
    qualities = torque_budget_quality_batch(
        [perturb_contacts_rigidly(grasp, X) for X in seen], 0.5, 0.04, ORIGIN
    )
    assert robust == pytest.approx(np.quantile(qualities, 0.25), rel=1e-12)
    assert np.ptp(qualities) > 0
    translations = np.array([X.translation() for X in seen])
    angles = np.array([X.rotation().ToAngleAxis().angle() for X in seen])
    assert np.std(translations) == pytest.approx(sigma_p, rel=0.3)
    # |rotation vector| has RMS sqrt(3) sigma_r.
    assert np.sqrt(np.mean(angles**2)) == pytest.approx(np.sqrt(3) * sigma_r, rel=0.3)
    # The default rigid perturbation draws the same samples from the same seed.
    assert robust_quality(
        grasp,
        0.5,
        0.04,
        ORIGIN,
        sigma_position=sigma_p,
        sigma_rotation=sigma_r,
        num_samples=48,
        quantile=0.25,
        rng=np.random.default_rng(9),
    ) == pytest.approx(robust, rel=1e-12)


def test_robust_quality_counts_lost_contact_as_zero():
    # A perturbation after which no finger touches holds nothing: quality 0. With every
    # other sample lost, the median is the midpoint of 0 and the lowest held quality at most.
    grasp = random_force_closure_grasps(np.random.default_rng(11), 1)[0]
    calls = []

    def contacts_fn(X_perturb: RigidTransform) -> GraspContacts | None:
        calls.append(X_perturb)
        return perturb_contacts_rigidly(grasp, X_perturb) if len(calls) % 2 else None

    median = robust_quality(
        contacts_fn,
        0.5,
        0.04,
        ORIGIN,
        sigma_position=0.002,
        sigma_rotation=0.05,
        num_samples=10,
        quantile=0.5,
        rng=np.random.default_rng(12),
    )
    held = torque_budget_quality_batch(
        [perturb_contacts_rigidly(grasp, X) for X in calls[::2]], 0.5, 0.04, ORIGIN
    )
    assert median == pytest.approx(0.5 * np.sort(held)[0], rel=1e-12)


def test_perturb_contacts_rigidly_moves_points_normals_and_jacobians():
    grasp = random_grasp(np.random.default_rng(10))
    X = RigidTransform(RollPitchYaw(0.1, 0.2, -0.3), [0.01, 0.0, -0.02])
    R = X.rotation().matrix()
    moved = perturb_contacts_rigidly(grasp, X)
    np.testing.assert_allclose(moved.p_O, grasp.p_O @ R.T + X.translation(), atol=1e-15)
    np.testing.assert_allclose(moved.n_O, grasp.n_O @ R.T, atol=1e-15)
    np.testing.assert_allclose(moved.J[2], R @ grasp.J[2], atol=1e-15)


def test_measure_quality_throughput_smoke():
    assert measure_quality_throughput(num_grasps=8, seed=1) > 0


def test_bad_inputs_name_the_value():
    p, n = box_contacts(0.5)
    J, tau = tuple(np.eye(3) for _ in p), tuple(np.ones(3) for _ in p)
    bad_n = n.copy()
    bad_n[2] = 0.0
    with pytest.raises(ValueError, match=r"n_O row 2 has norm 0.0; normals must be unit"):
        GraspContacts(p_O=p, n_O=bad_n, finger_index=np.arange(12), J=J, tau_max=tau)
    with pytest.raises(ValueError, match=r"p_O must have shape \(n, 3\); got \(12, 2\)"):
        GraspContacts(p_O=p[:, :2], n_O=n, finger_index=np.arange(12), J=J, tau_max=tau)
    with pytest.raises(ValueError, match=r"J\[1\] has shape \(3, 2\)"):
        GraspContacts(
            p_O=p, n_O=n, finger_index=np.arange(12), J=(J[0], np.ones((3, 2)), *J[2:]), tau_max=tau
        )
    with pytest.raises(ValueError, match=r"tau_max\[0\]\[1\] = -1.0"):
        GraspContacts(
            p_O=p, n_O=n, finger_index=np.arange(12), J=J, tau_max=(np.array([1, -1, 1]), *tau[1:])
        )
    with pytest.raises(ValueError, match=r"finger_index\[11\] = 12 is out of range"):
        GraspContacts(p_O=p, n_O=n, finger_index=np.arange(1, 13), J=J, tau_max=tau)
    with pytest.raises(ValueError, match=r"t_O row 0 .* is parallel to its normal"):
        friction_cone_edges(n, 0.5, t=n)
    with pytest.raises(ValueError, match=r"mu = -0.1"):
        ferrari_canny_l1(p, n, -0.1, 1.0, ORIGIN)
    with pytest.raises(ValueError, match=r"characteristic_length = 0.0"):
        ferrari_canny_linf(p, n, 0.5, 0.0, ORIGIN)
    with pytest.raises(ValueError, match=r"num_edges = 2"):
        friction_cone_edges(n, 0.5, num_edges=2)
    with pytest.raises(ValueError, match=r"center_O must be a finite \(3,\) point"):
        grasp_matrix_rows(p, [0.0, np.nan, 0.0], 1.0)
    with pytest.raises(ValueError, match=r"num_starts = 0"):
        DirectionSearch(num_starts=0)
    three_on_one_finger = GraspContacts(
        p_O=p[:3], n_O=n[:3], finger_index=np.zeros(3, int), J=J[:3], tau_max=tau[:1]
    )
    with pytest.raises(ValueError, match=r"a finger has 3 contacts; vertex enumeration"):
        torque_budget_support(three_on_one_finger, 0.5, 1.0, ORIGIN, np.eye(6))
    grasp = cartesian_fingers(p, n, 1.0)
    fewer = cartesian_fingers(p[:6], n[:6], 1.0)
    with pytest.raises(ValueError, match=r"contacts\[1\] has \(finger_index, joints per finger"):
        torque_budget_quality_batch([grasp, fewer], 0.5, 1.0, ORIGIN)
    with pytest.raises(ValueError, match=r"quantile = 1.5"):
        robust_quality(
            grasp,
            0.5,
            1.0,
            ORIGIN,
            sigma_position=0.0,
            sigma_rotation=0.0,
            quantile=1.5,
            rng=np.random.default_rng(0),
        )
