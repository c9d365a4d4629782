"""Grasp quality metrics: Ferrari-Canny epsilon variants and the paper's torque-budget metric.

All metrics work in the object frame O on contacts the caller supplies (no hand model here).
A contact force f (applied by the finger to the object) maps to the wrench
``[f; (p_O - center_O) x f / L]``; dividing the torque by a characteristic length L (for
example the object's largest radius about its center) gives forces and torques one unit, so
every quality below is a force in newtons (per unit normal force for the classic metrics).
Friction cones are linearised with ``num_edges`` edges of unit normal component.

* :func:`ferrari_canny_l1`: radius of the largest origin-centred ball inside the convex hull
  of all cone-edge wrenches (total normal force at most 1), computed exactly with Qhull.
* :func:`ferrari_canny_linf`: the same radius for the Minkowski sum over contacts of
  ``conv{0, edge wrenches}`` (each contact up to unit normal force independently).
* :func:`torque_budget_quality`: the paper's metric. Each finger pushes independently with
  any force in its friction cone(s) whose joint torques ``J^T f`` stay within ``tau_max``;
  the quality is the smallest external wrench that breaks the grasp, i.e. the radius of the
  largest origin-centred ball inside ``W = sum_i G_i F_i``. Fingers with up to two contacts
  use closed-form polytope vertices (vectorised over grasps); with more, linear programs.

The last two are the minimum over unit wrench directions d of a support function
``h_W(d) = max_{w in W} d.w``, found by :class:`DirectionSearch`: h at a fixed, seeded set of
directions on S^5 picks a few starts, and from each a couple of rounds of ray shooting (a
small LP per start, batched interior-point) move to the normal of the facet of W that the ray
along the start crosses. Every evaluated direction gives ``h_W(d) >= epsilon``, so results are
upper bounds on the exact value, equal to it (to about 1e-9) whenever a shot lands on the
closest facet: on small cases ``ferrari_canny_linf_exact`` confirms this for most grasps, and
on random four-finger grasps the default search matches a 30 times costlier one (8 starts,
5 shots, 4000 directions) to 1e-6 on 81 % of them, with 90 % within 0.4 %. The coarse
directions alone (``num_shots=0``) are far from enough in six dimensions: on the same grasps
1000 (4000) directions overestimate epsilon by a median of 200 % (150 %) and report 55 %
(45 %) of the grasps that are not force closure as positive.

A metric returns exactly 0.0 when the cone-edge wrenches span fewer than six dimensions or
the search finds a direction with ``h_W(d) <= 0`` (the origin is not strictly inside W); a
grasp whose origin lies just outside W in a direction the search misses can still come out
slightly positive, as for any direction-sampled epsilon.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
import time
from collections.abc import Callable, Sequence

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.solvers import MathematicalProgram, SolutionResult, Solve
from scipy.spatial import ConvexHull, QhullError

# Relative tolerances for rounding in polytope membership and rank decisions (numerical
# constants, not tunables).
_FEASIBILITY_TOL = 1e-9
_SINGULAR_TOL = 1e-10
_UNIT_NORMAL_TOL = 1e-6
# Most contacts per finger whose force-polytope vertices are enumerated; the count of vertices
# grows about tenfold per contact.
_MAX_VERTEX_CONTACTS = 2


@dataclasses.dataclass(frozen=True)
class GraspContacts:
    """Contacts of a grasp, expressed in the object frame O.

    Arrays are copied, converted to float (int for ``finger_index``) and made read-only.

    Attributes:
        p_O: (n, 3) contact points in O [m].
        n_O: (n, 3) unit inward surface normals in O: the direction a finger pushes.
        finger_index: (n,) which finger each contact belongs to, in ``range(len(tau_max))``.
        J: per contact, the (3, m_i) translational Jacobian of the contact point on the finger
            with respect to that finger's m_i actuated joints, expressed in O, so the finger's
            joint torques are ``sum_c J[c]^T f_c`` over its contacts.
        tau_max: per finger, the (m_i,) joint torque limits [Nm], all positive.
        t_O: optional (n, 3) tangent reference per contact; the first friction cone edge
            leans towards it. None picks one from each normal (see ``friction_cone_edges``).
            Give it (and transform it with the contacts) when exact frame invariance matters.
    """

    p_O: np.ndarray
    n_O: np.ndarray
    finger_index: np.ndarray
    J: tuple[np.ndarray, ...]
    tau_max: tuple[np.ndarray, ...]
    t_O: np.ndarray | None = None

    def __post_init__(self) -> None:
        p_O = _as_points("p_O", self.p_O)
        n = p_O.shape[0]
        if n == 0:
            raise ValueError("p_O has no rows; GraspContacts needs at least one contact")
        n_O = _as_unit_rows("n_O", self.n_O, n)
        finger_index = np.array(self.finger_index)
        if finger_index.shape != (n,) or not np.issubdtype(finger_index.dtype, np.integer):
            raise ValueError(
                f"finger_index must be an integer array of shape ({n},); got dtype "
                f"{finger_index.dtype} and shape {finger_index.shape}"
            )
        tau_max = tuple(np.array(t, dtype=float) for t in self.tau_max)
        for i, tau in enumerate(tau_max):
            if tau.ndim != 1 or tau.size == 0:
                raise ValueError(f"tau_max[{i}] must be a non-empty 1-D array; got {tau.shape}")
            bad = np.flatnonzero(~(np.isfinite(tau) & (tau > 0)))
            if bad.size:
                j = bad[0]
                raise ValueError(
                    f"tau_max[{i}][{j}] = {tau[j]}; joint torque limits must be positive and finite"
                )
        for c, i in enumerate(finger_index):
            if not 0 <= i < len(tau_max):
                raise ValueError(
                    f"finger_index[{c}] = {i} is out of range; tau_max lists {len(tau_max)} "
                    f"fingers (0..{len(tau_max) - 1})"
                )
        if len(self.J) != n:
            raise ValueError(f"J must hold one Jacobian per contact ({n}); got {len(self.J)}")
        J = tuple(np.array(Jc, dtype=float) for Jc in self.J)
        for c, Jc in enumerate(J):
            m = tau_max[finger_index[c]].size
            if Jc.shape != (3, m):
                raise ValueError(
                    f"J[{c}] has shape {Jc.shape}; contact {c} is on finger {finger_index[c]}, "
                    f"which has {m} joints (len(tau_max[{finger_index[c]}])), so (3, {m})"
                )
            if not np.all(np.isfinite(Jc)):
                raise ValueError(f"J[{c}] has non-finite entries: {Jc.tolist()}")
        t_O = None if self.t_O is None else _as_points("t_O", self.t_O, n)
        if t_O is not None:
            _tangent_basis(n_O, t_O)  # Rejects references parallel to their normals.
        for name, value in [("p_O", p_O), ("n_O", n_O), ("finger_index", finger_index)]:
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        for value in (*J, *tau_max, *([] if t_O is None else [t_O])):
            value.setflags(write=False)
        object.__setattr__(self, "J", J)
        object.__setattr__(self, "tau_max", tau_max)
        object.__setattr__(self, "t_O", t_O)

    @property
    def num_contacts(self) -> int:
        """Number of contacts n."""
        return self.p_O.shape[0]

    @property
    def num_fingers(self) -> int:
        """Number of fingers (entries of ``tau_max``), with or without contacts."""
        return len(self.tau_max)


@dataclasses.dataclass(frozen=True)
class DirectionSearch:
    """How the minimum of a support function over unit wrench directions is searched."""

    num_directions: int = 250
    """Seeded Gaussian directions on S^5 (the 12 +-axis directions are always added); they
    only pick the starts, so few suffice."""
    num_starts: int = 3
    """Coarse minima, at least 60 degrees apart where possible, refined independently."""
    num_shots: int = 2
    """Ray-shooting rounds per start; 0 keeps the coarse minimum (fast but crude: see the
    module docstring)."""
    seed: int = 0
    """Seed of the coarse directions."""

    def __post_init__(self) -> None:
        for name in ("num_directions", "num_starts"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} = {getattr(self, name)}; it must be >= 1")
        if self.num_shots < 0:
            raise ValueError(f"num_shots = {self.num_shots}; it must be >= 0")
        if self.num_starts > self.num_directions + 12:
            raise ValueError(
                f"num_starts = {self.num_starts} exceeds the {self.num_directions + 12} "
                "coarse directions"
            )

    def directions(self) -> np.ndarray:
        """The coarse set of unit directions, (num_directions + 12, 6)."""
        return default_wrench_directions(self.num_directions, self.seed)


@functools.lru_cache(maxsize=8)
def default_wrench_directions(num_directions: int = 250, seed: int = 0) -> np.ndarray:
    """Deterministic, well-spread unit directions on S^5 for support-function searches.

    Args:
        num_directions: Number of seeded Gaussian directions (normalised).
        seed: Seed of the numpy Generator that draws them.

    Returns:
        (num_directions + 12, 6) read-only array: the Gaussian directions followed by the
        +-axis directions (pure forces and pure torques along each axis of O).
    """
    gaussian = np.random.default_rng(seed).standard_normal((num_directions, 6))
    gaussian /= np.linalg.norm(gaussian, axis=1, keepdims=True)
    directions = np.concatenate([gaussian, np.eye(6), -np.eye(6)])
    directions.setflags(write=False)
    return directions


def friction_cone_edges(
    n: np.ndarray, mu: float, num_edges: int = 8, t: np.ndarray | None = None
) -> np.ndarray:
    """Edges of linearised Coulomb friction cones, each with unit normal component.

    Edge k of contact c is ``n_c + mu (cos(theta_k) t1_c + sin(theta_k) t2_c)`` with
    ``theta_k = 2 pi k / num_edges``, ``t1_c`` the part of ``t_c`` orthogonal to ``n_c``
    (normalised) and ``t2_c = n_c x t1_c``. The polygon is inscribed in the true cone.

    Args:
        n: (n, 3) unit inward normals.
        mu: Coulomb friction coefficient, >= 0.
        num_edges: Number of cone edges k, >= 3.
        t: Optional (n, 3) tangent references. None uses ``a x n`` with a the coordinate axis
            least aligned with n (deterministic, but it switches where two components of n
            tie, so the polygon's orientation about n is not frame invariant).

    Returns:
        (n, k, 3) cone edges.
    """
    n = _as_unit_rows("n", n)
    _check_mu(mu)
    _check_num_edges(num_edges)
    t1, t2 = _tangent_basis(n, t)
    theta = 2.0 * np.pi * np.arange(num_edges) / num_edges
    tangent = (
        np.cos(theta)[None, :, None] * t1[:, None] + np.sin(theta)[None, :, None] * t2[:, None]
    )
    return n[:, None, :] + mu * tangent


def grasp_matrix_rows(
    p_O: np.ndarray, center_O: np.ndarray, characteristic_length: float
) -> np.ndarray:
    """Per-contact maps from a contact force to the scaled object wrench.

    Args:
        p_O: (n, 3) contact points in O [m].
        center_O: (3,) point about which torques are taken (e.g. the object's center) [m].
        characteristic_length: L [m] dividing the torque rows, > 0.

    Returns:
        (n, 6, 3) matrices ``G_c = [I; skew(p_c - center) / L]`` so ``w = G_c f``.
    """
    p_O = _as_points("p_O", p_O)
    return _grasp_matrices(p_O, _as_center(center_O), _check_length(characteristic_length))


def ferrari_canny_l1(
    p_O: np.ndarray,
    n_O: np.ndarray,
    mu: float,
    characteristic_length: float,
    center_O: np.ndarray,
    num_edges: int = 8,
    t_O: np.ndarray | None = None,
) -> float:
    """Classic Ferrari-Canny epsilon: inradius about the origin of conv(all edge wrenches).

    This is the smallest wrench that breaks the grasp when the contacts' normal forces sum to
    at most 1. Exact (Qhull facets of the 6-D hull).

    Args:
        p_O: (n, 3) contact points in O [m].
        n_O: (n, 3) unit inward normals in O.
        mu: Friction coefficient, >= 0.
        characteristic_length: Torque scaling length L [m].
        center_O: (3,) torque reference point in O [m].
        num_edges: Friction cone edges per contact.
        t_O: Optional (n, 3) tangent references (see ``friction_cone_edges``).

    Returns:
        Epsilon (per unit total normal force), or exactly 0.0 when the origin is not strictly
        inside the hull (not force closure) or the hull is flat (rank-deficient wrenches).
    """
    W = _edge_wrenches(p_O, n_O, mu, characteristic_length, center_O, num_edges, t_O)
    points = np.unique(W.reshape(-1, 6), axis=0)
    if points.shape[0] < 7 or np.linalg.matrix_rank(points - points.mean(axis=0)) < 6:
        return 0.0
    try:
        hull = ConvexHull(points)
    except QhullError:  # Qhull's own verdict that the points are (nearly) flat.
        return 0.0
    # equations rows are [unit outward normal, offset] with normal.x + offset <= 0 inside.
    distance = -hull.equations[:, -1].max()
    scale = np.abs(points).max()
    return float(distance) if distance > _FEASIBILITY_TOL * scale else 0.0


def ferrari_canny_linf(
    p_O: np.ndarray,
    n_O: np.ndarray,
    mu: float,
    characteristic_length: float,
    center_O: np.ndarray,
    num_edges: int = 8,
    t_O: np.ndarray | None = None,
    search: DirectionSearch | None = None,
) -> float:
    """L-infinity Ferrari-Canny epsilon: every contact applies up to unit normal force.

    The wrench set is the Minkowski sum over contacts of ``conv{0, edge wrenches}``, with
    support function ``h(d) = sum_c max(0, max_k d.w_ck)``; the result is its minimum over the
    unit directions visited by ``search`` (an upper bound on the exact epsilon, see the module
    docstring and ``ferrari_canny_linf_exact``).

    Args:
        p_O: (n, 3) contact points in O [m].
        n_O: (n, 3) unit inward normals in O.
        mu: Friction coefficient, >= 0.
        characteristic_length: Torque scaling length L [m].
        center_O: (3,) torque reference point in O [m].
        num_edges: Friction cone edges per contact.
        t_O: Optional (n, 3) tangent references (see ``friction_cone_edges``).
        search: Direction search settings; None uses ``DirectionSearch()``.

    Returns:
        Epsilon per unit normal force, or exactly 0.0 when not force closure.
    """
    W = _edge_wrenches(p_O, n_O, mu, characteristic_length, center_O, num_edges, t_O)
    vertices = np.concatenate([np.zeros((W.shape[0], 1, 6)), W], axis=1)[None]
    return float(_quality_from_vertices(vertices, None, W[None], search or DirectionSearch())[0])


def ferrari_canny_linf_exact(
    p_O: np.ndarray,
    n_O: np.ndarray,
    mu: float,
    characteristic_length: float,
    center_O: np.ndarray,
    num_edges: int = 8,
    t_O: np.ndarray | None = None,
    max_candidates: int = 2_000_000,
) -> float:
    """Exact L-infinity epsilon by enumerating candidate facet normals (small cases only).

    Every facet of a Minkowski sum in R^6 is orthogonal to five independent edges of the
    summands, here ``conv{0, w_c1..w_ck}`` with edges ``w_ck`` and ``w_ck - w_c(k+1)``. The
    minimum of ``h`` over the unit normals of all 5-subsets of edge directions is therefore
    the exact epsilon; non-facet subsets only add values ``>= epsilon``. Cost grows as
    C(2 n k, 5).

    Args:
        p_O: (n, 3) contact points in O [m].
        n_O: (n, 3) unit inward normals in O.
        mu: Friction coefficient, >= 0.
        characteristic_length: Torque scaling length L [m].
        center_O: (3,) torque reference point in O [m].
        num_edges: Friction cone edges per contact.
        t_O: Optional (n, 3) tangent references (see ``friction_cone_edges``).
        max_candidates: Largest number of 5-subsets to enumerate.

    Returns:
        Exact epsilon per unit normal force, or exactly 0.0 when not force closure.

    Raises:
        ValueError: If the enumeration would exceed ``max_candidates``.
    """
    W = _edge_wrenches(p_O, n_O, mu, characteristic_length, center_O, num_edges, t_O)
    if np.linalg.matrix_rank(W.reshape(-1, 6)) < 6:
        return 0.0
    edges = np.concatenate([W, W - np.roll(W, -1, axis=1)], axis=1).reshape(-1, 6)
    edges = _unique_directions(edges)
    num_candidates = math.comb(edges.shape[0], 5)
    if num_candidates > max_candidates:
        raise ValueError(
            f"{edges.shape[0]} distinct edge directions give {num_candidates} candidate "
            f"facets, more than max_candidates = {max_candidates}; use ferrari_canny_linf"
        )
    subsets = np.array(list(itertools.combinations(range(edges.shape[0]), 5)))
    best = np.inf
    for chunk in np.array_split(subsets, max(1, subsets.shape[0] // 20000)):
        normals = _hyperplane_normals(edges[chunk])
        normals = normals[np.linalg.norm(normals, axis=1) > 0.5]
        d = np.concatenate([normals, -normals])
        h = np.maximum(np.einsum("mx,ckx->mck", d, W).max(axis=2), 0.0).sum(axis=1)
        best = min(best, h.min(initial=np.inf))
    return float(best) if best > _FEASIBILITY_TOL * np.abs(W).max() else 0.0


def torque_budget_support(
    contacts: GraspContacts,
    mu: float,
    characteristic_length: float,
    center_O: np.ndarray,
    directions: np.ndarray,
    num_edges: int = 8,
) -> np.ndarray:
    """Support function h_W(d) of the torque-budget wrench set, from polytope vertices.

    Args:
        contacts: The grasp.
        mu: Friction coefficient, >= 0.
        characteristic_length: Torque scaling length L [m].
        center_O: (3,) torque reference point in O [m].
        directions: (M, 6) wrench directions (need not be unit).
        num_edges: Friction cone edges per contact.

    Returns:
        (M,) values ``sum_i max_{f in F_i} d.G_i f``; +inf where a finger's admissible force
        set is unbounded along d (a force in its cone(s) that needs no joint torque).
    """
    vertices, rays, _ = _torque_budget_polytopes(
        [contacts], mu, characteristic_length, center_O, num_edges
    )
    return _support(vertices, rays, _as_directions(directions))[0]


def torque_budget_support_lp(
    contacts: GraspContacts,
    mu: float,
    characteristic_length: float,
    center_O: np.ndarray,
    directions: np.ndarray,
    num_edges: int = 8,
) -> np.ndarray:
    """Reference support function h_W(d): one linear program per direction.

    Forces are parameterised by non-negative cone-edge weights (a V-representation, unlike the
    half-spaces of ``torque_budget_support``), the finger torque limits are linear
    constraints, and Drake's ``Solve`` picks the LP solver.

    Args:
        contacts: The grasp.
        mu: Friction coefficient, >= 0.
        characteristic_length: Torque scaling length L [m].
        center_O: (3,) torque reference point in O [m].
        directions: (M, 6) wrench directions.
        num_edges: Friction cone edges per contact.

    Returns:
        (M,) support values; +inf where the LP is unbounded.

    Raises:
        RuntimeError: If a solve fails for a reason other than unboundedness.
    """
    lp = _TorqueBudgetLp(contacts, mu, characteristic_length, center_O, num_edges)
    return np.array([lp.support(d)[0] for d in _as_directions(directions)])


def torque_budget_quality(
    contacts: GraspContacts,
    mu: float,
    characteristic_length: float,
    center_O: np.ndarray,
    num_edges: int = 8,
    search: DirectionSearch | None = None,
) -> float:
    """The paper's quality: smallest external wrench that breaks the grasp on a torque budget.

    Each finger i pushes independently with contact forces in its friction cones whose joint
    torques satisfy ``|sum_c J_c^T f_c| <= tau_max_i``; this gives a force polytope F_i whose
    vertices are enumerated in closed form. The quality is the radius of the largest
    origin-centred ball inside ``W = sum_i G_i F_i``, searched as the minimum of h_W over
    unit directions (see the module docstring). It scales linearly with ``tau_max``.

    Args:
        contacts: The grasp.
        mu: Friction coefficient, >= 0.
        characteristic_length: Torque scaling length L [m].
        center_O: (3,) torque reference point in O [m].
        num_edges: Friction cone edges per contact.
        search: Direction search settings; None uses ``DirectionSearch()``.

    Returns:
        Quality [N] (torques divided by L), or exactly 0.0 when not force closure.
    """
    return float(
        torque_budget_quality_batch(
            [contacts], mu, characteristic_length, center_O, num_edges, search
        )[0]
    )


def torque_budget_quality_batch(
    contacts: Sequence[GraspContacts],
    mu: float,
    characteristic_length: float,
    center_O: np.ndarray,
    num_edges: int = 8,
    search: DirectionSearch | None = None,
) -> np.ndarray:
    """``torque_budget_quality`` for B grasps sharing one contact structure, vectorised.

    A finger with three or more contacts has thousands of force-polytope vertices (about 2000
    for three), where the LP path is several times faster; such batches are evaluated grasp by
    grasp with ``torque_budget_quality_lp``, which returns the same values.

    Args:
        contacts: B grasps with equal ``finger_index`` and Jacobian shapes.
        mu: Friction coefficient, >= 0.
        characteristic_length: Torque scaling length L [m].
        center_O: (3,) or (B, 3) torque reference point(s) in O [m].
        num_edges: Friction cone edges per contact.
        search: Direction search settings; None uses ``DirectionSearch()``.

    Returns:
        (B,) qualities [N].
    """
    if len(contacts) and np.bincount(contacts[0].finger_index).max() >= _MAX_VERTEX_CONTACTS + 1:
        centers = np.broadcast_to(np.array(center_O, dtype=float), (len(contacts), 3))
        return np.array(
            [
                torque_budget_quality_lp(g, mu, characteristic_length, c, num_edges, search)
                for g, c in zip(contacts, centers, strict=True)
            ]
        )
    vertices, rays, edge_wrenches = _torque_budget_polytopes(
        contacts, mu, characteristic_length, center_O, num_edges
    )
    return _quality_from_vertices(vertices, rays, edge_wrenches, search or DirectionSearch())


def torque_budget_quality_lp(
    contacts: GraspContacts,
    mu: float,
    characteristic_length: float,
    center_O: np.ndarray,
    num_edges: int = 8,
    search: DirectionSearch | None = None,
) -> float:
    """Reference ``torque_budget_quality`` from linear programs (Drake's ``Solve``).

    Same coarse directions and starts; each ray shot is an exact LP whose multipliers give the
    facet normal, and every support value is an LP: a few hundred LPs, about 50 ms per grasp.
    The reference in tests, and the engine for fingers with three or more contacts.

    Args:
        contacts: The grasp.
        mu: Friction coefficient, >= 0.
        characteristic_length: Torque scaling length L [m].
        center_O: (3,) torque reference point in O [m].
        num_edges: Friction cone edges per contact.
        search: Direction search settings; None uses ``DirectionSearch()``.

    Returns:
        Quality [N], or exactly 0.0 when not force closure.
    """
    lp = _TorqueBudgetLp(contacts, mu, characteristic_length, center_O, num_edges)
    search = search or DirectionSearch()
    coarse = search.directions()
    h = np.array([lp.support(d)[0] for d in coarse])[None]
    starts = _distinct_starts(h, coarse, search.num_starts)
    u, best = coarse[starts[0]], h[0, starts[0]]
    for shot_index in range(search.num_shots):
        for i, ray in enumerate(_tilted(u, search, shot_index)):
            normal = lp.ray_shot_normal(ray)
            h_normal = np.inf if normal is None else lp.support(normal)[0]
            if h_normal < best[i]:
                u[i], best[i] = normal, h_normal
    return float(_epsilon_or_zero(best[None].min(axis=1), lp.edge_wrenches[None])[0])


def perturb_contacts_rigidly(contacts: GraspContacts, X_perturb: RigidTransform) -> GraspContacts:
    """Default perturbation for ``robust_quality``: move the contacts rigidly within O.

    Points, normals, tangents and Jacobians are mapped by ``X_perturb`` (expressed in O), as
    if the hand sat displaced by it relative to the object. The points then leave the object
    surface; a planner that can recompute contacts should pass its own function instead.

    Args:
        contacts: Nominal contacts.
        X_perturb: Rigid displacement of the hand relative to the object, in O.

    Returns:
        The displaced contacts.
    """
    R = X_perturb.rotation().matrix()
    return GraspContacts(
        p_O=contacts.p_O @ R.T + X_perturb.translation(),
        n_O=contacts.n_O @ R.T,
        finger_index=contacts.finger_index,
        J=tuple(R @ Jc for Jc in contacts.J),
        tau_max=contacts.tau_max,
        t_O=None if contacts.t_O is None else contacts.t_O @ R.T,
    )


def robust_quality(
    contacts: GraspContacts | Callable[[RigidTransform], GraspContacts | None],
    mu: float,
    characteristic_length: float,
    center_O: np.ndarray,
    *,
    sigma_position: float,
    sigma_rotation: float,
    num_samples: int = 32,
    quantile: float = 0.1,
    rng: np.random.Generator,
    num_edges: int = 8,
    search: DirectionSearch | None = None,
) -> float:
    """Torque-budget quality under sampled hand-object pose errors, as a low quantile.

    Perturbations ``X_perturb`` have a translation drawn from N(0, sigma_position^2 I) and a
    rotation vector drawn from N(0, sigma_rotation^2 I), both in O. The default quantile 0.1
    is the quality that 90 % of the perturbed grasps reach: a robust score that, unlike the
    minimum, does not hinge on one unlucky sample.

    Args:
        contacts: Nominal contacts, displaced by ``perturb_contacts_rigidly``; or a function
            mapping ``X_perturb`` to the contacts the perturbed grasp would have (e.g. the
            planner recomputing contacts with the object surface), None when no finger
            touches any more (quality 0).
        mu: Friction coefficient, >= 0.
        characteristic_length: Torque scaling length L [m].
        center_O: (3,) torque reference point in O [m].
        sigma_position: Standard deviation of the translation per axis [m], >= 0.
        sigma_rotation: Standard deviation of the rotation vector per axis [rad], >= 0.
        num_samples: Number of sampled perturbations N, >= 1.
        quantile: Reported quantile of the N qualities, in [0, 1] (linear interpolation).
        rng: Source of the perturbations.
        num_edges: Friction cone edges per contact.
        search: Direction search settings; None uses ``DirectionSearch()``.

    Returns:
        The ``quantile`` of the perturbed qualities [N].
    """
    for name, value in [("sigma_position", sigma_position), ("sigma_rotation", sigma_rotation)]:
        if not (np.isfinite(value) and value >= 0):
            raise ValueError(f"{name} = {value}; it must be finite and >= 0")
    if num_samples < 1:
        raise ValueError(f"num_samples = {num_samples}; it must be >= 1")
    if not 0.0 <= quantile <= 1.0:
        raise ValueError(f"quantile = {quantile}; it must lie in [0, 1]")
    if isinstance(contacts, GraspContacts):
        nominal = contacts

        def contacts_fn(X_perturb: RigidTransform) -> GraspContacts:
            return perturb_contacts_rigidly(nominal, X_perturb)
    else:
        contacts_fn = contacts
    samples = []
    for _ in range(num_samples):
        rotation_vector = sigma_rotation * rng.standard_normal(3)
        angle = np.linalg.norm(rotation_vector)
        axis = rotation_vector / angle if angle > 0 else np.array([0.0, 0.0, 1.0])
        R = RotationMatrix(AngleAxis(angle, axis))
        samples.append(contacts_fn(RigidTransform(R, sigma_position * rng.standard_normal(3))))
    qualities = np.zeros(num_samples)
    # Batch the samples that share a contact structure (which fingers touch, and how often).
    groups: dict[tuple, list[int]] = {}
    for i, sample in enumerate(samples):
        if sample is not None:
            groups.setdefault(_structure_key(sample), []).append(i)
    for members in groups.values():
        qualities[members] = torque_budget_quality_batch(
            [samples[i] for i in members], mu, characteristic_length, center_O, num_edges, search
        )
    return float(np.quantile(qualities, quantile))


def measure_quality_throughput(
    num_grasps: int = 2000,
    seed: int = 0,
    search: DirectionSearch | None = None,
    clock: Callable[[], float] = time.process_time,
) -> float:
    """Times ``torque_budget_quality_batch`` on random four-finger fingertip grasps.

    The grasps put one contact per finger on a sphere of radius 4 cm with normals tilted up to
    about 20 degrees from the radial direction, Jacobians with 3 joints and entries of a few
    centimetres, 1 Nm torque limits and mu = 0.5; about half are force closure.

    Args:
        num_grasps: Number of grasps B evaluated in one batch.
        seed: Seed of the random grasps.
        search: Direction search settings; None uses ``DirectionSearch()``.
        clock: The clock timed: the default, this process's CPU time (all its threads, so
            per core and insensitive to other load on the machine); ``time.perf_counter``
            for wall time.

    Returns:
        Quality evaluations per second of `clock` (contact construction excluded).
    """
    rng = np.random.default_rng(seed)
    radius = 0.04
    grasps = []
    for _ in range(num_grasps):
        u = rng.standard_normal((4, 3))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        n = -u + 0.35 * rng.standard_normal((4, 3))
        grasps.append(
            GraspContacts(
                p_O=radius * u,
                n_O=n / np.linalg.norm(n, axis=1, keepdims=True),
                finger_index=np.arange(4),
                J=tuple(0.05 * rng.standard_normal((4, 3, 3))),
                tau_max=tuple(np.ones((4, 3))),
            )
        )
    start = clock()
    torque_budget_quality_batch(grasps, 0.5, radius, np.zeros(3), search=search)
    return num_grasps / (clock() - start)


# ----------------------------------------------------------------------------------------------
# Validation helpers.


def _as_points(name: str, value: np.ndarray, num_rows: int | None = None) -> np.ndarray:
    array = np.array(value, dtype=float)
    if (
        array.ndim != 2
        or array.shape[1] != 3
        or (num_rows is not None and array.shape[0] != num_rows)
    ):
        expected = f"({'n' if num_rows is None else num_rows}, 3)"
        raise ValueError(f"{name} must have shape {expected}; got {array.shape}")
    bad = np.flatnonzero(~np.all(np.isfinite(array), axis=1))
    if bad.size:
        raise ValueError(f"{name} row {bad[0]} is not finite: {array[bad[0]].tolist()}")
    return array


def _as_unit_rows(name: str, value: np.ndarray, num_rows: int | None = None) -> np.ndarray:
    array = _as_points(name, value, num_rows)
    norms = np.linalg.norm(array, axis=1)
    bad = np.flatnonzero(np.abs(norms - 1.0) > _UNIT_NORMAL_TOL)
    if bad.size:
        raise ValueError(
            f"{name} row {bad[0]} has norm {norms[bad[0]]}; normals must be unit (within "
            f"{_UNIT_NORMAL_TOL})"
        )
    return array / norms[:, None]


def _as_center(center_O: np.ndarray) -> np.ndarray:
    center = np.array(center_O, dtype=float)
    if center.shape != (3,) or not np.all(np.isfinite(center)):
        raise ValueError(f"center_O must be a finite (3,) point; got {center.tolist()}")
    return center


def _as_directions(directions: np.ndarray) -> np.ndarray:
    array = np.array(directions, dtype=float)
    if array.ndim != 2 or array.shape[1] != 6 or not np.all(np.isfinite(array)):
        raise ValueError(f"directions must be a finite (M, 6) array; got shape {array.shape}")
    return array


def _check_mu(mu: float) -> float:
    if not (np.isfinite(mu) and mu >= 0):
        raise ValueError(f"mu = {mu}; the friction coefficient must be finite and >= 0")
    return float(mu)


def _check_num_edges(num_edges: int) -> int:
    if int(num_edges) != num_edges or num_edges < 3:
        raise ValueError(f"num_edges = {num_edges}; the linearised cone needs >= 3 edges")
    return int(num_edges)


def _check_length(characteristic_length: float) -> float:
    if not (np.isfinite(characteristic_length) and characteristic_length > 0):
        raise ValueError(
            f"characteristic_length = {characteristic_length}; it must be finite and > 0"
        )
    return float(characteristic_length)


def _structure_key(contacts: GraspContacts) -> tuple:
    """What grasps batched together must share: contacts per finger, joints, tangents."""
    return (
        tuple(contacts.finger_index.tolist()),
        tuple(t.size for t in contacts.tau_max),
        contacts.t_O is None,
    )


# ----------------------------------------------------------------------------------------------
# Geometry.


def _tangent_basis(n: np.ndarray, t: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal tangents (t1, t2) with t2 = n x t1, from references t or from n alone."""
    if t is None:
        axis = np.eye(3)[np.argmin(np.abs(n), axis=1)]
        t1 = np.cross(axis, n)
    else:
        t = _as_points("t_O", t, n.shape[0])
        t1 = t - np.sum(t * n, axis=1, keepdims=True) * n
        norms = np.linalg.norm(t1, axis=1)
        bad = np.flatnonzero(norms < _UNIT_NORMAL_TOL * np.linalg.norm(t, axis=1) + 1e-300)
        if bad.size:
            raise ValueError(f"t_O row {bad[0]} = {t[bad[0]].tolist()} is parallel to its normal")
    t1 = t1 / np.linalg.norm(t1, axis=1, keepdims=True)
    return t1, np.cross(n, t1)


def _cone_halfspaces(n: np.ndarray, mu: float, num_edges: int, t: np.ndarray | None) -> np.ndarray:
    """(n, k + 1, 3) rows a with a.f <= 0 exactly for f in the linearised cone.

    Facet k joins edges k and k + 1: its outward tangent normal m_k at angle
    theta_k + pi / k satisfies m_k.f <= mu cos(pi / k) n.f. The last row, -n, keeps the cone
    on the pushing side also when mu = 0 (where the facets only force f onto n).
    """
    t1, t2 = _tangent_basis(n, t)
    theta = 2.0 * np.pi * (np.arange(num_edges) + 0.5) / num_edges
    m = np.cos(theta)[None, :, None] * t1[:, None] + np.sin(theta)[None, :, None] * t2[:, None]
    facets = m - mu * np.cos(np.pi / num_edges) * n[:, None, :]
    return np.concatenate([facets, -n[:, None, :]], axis=1)


def _edge_wrenches(
    p_O: np.ndarray,
    n_O: np.ndarray,
    mu: float,
    characteristic_length: float,
    center_O: np.ndarray,
    num_edges: int,
    t_O: np.ndarray | None,
) -> np.ndarray:
    """(n, k, 6) wrenches of the unit-normal-force cone edges."""
    p_O = _as_points("p_O", p_O)
    edges = friction_cone_edges(_as_unit_rows("n_O", n_O, p_O.shape[0]), mu, num_edges, t_O)
    G = grasp_matrix_rows(p_O, center_O, characteristic_length)
    return np.einsum("cwx,ckx->ckw", G, edges)


def _grasp_matrices(p: np.ndarray, center: np.ndarray, L: float) -> np.ndarray:
    """(..., 6, 3) rows [I; skew(p - center) / L] for points p (..., 3)."""
    r = (p - center) / L
    G = np.zeros(p.shape[:-1] + (6, 3))
    G[..., [0, 1, 2], [0, 1, 2]] = 1.0
    G[..., 3, 1], G[..., 3, 2] = -r[..., 2], r[..., 1]
    G[..., 4, 0], G[..., 4, 2] = r[..., 2], -r[..., 0]
    G[..., 5, 0], G[..., 5, 1] = -r[..., 1], r[..., 0]
    return G


def _unique_directions(vectors: np.ndarray) -> np.ndarray:
    """Drops zero vectors and duplicates up to sign, returning unit directions."""
    norms = np.linalg.norm(vectors, axis=1)
    units = vectors[norms > _FEASIBILITY_TOL * norms.max()]
    units = units / np.linalg.norm(units, axis=1, keepdims=True)
    # Orient each direction so its first clearly non-zero component is positive.
    first = np.argmax(np.abs(units) > 1e-9, axis=1)
    units *= np.sign(units[np.arange(units.shape[0]), first])[:, None]
    _, keep = np.unique(np.round(units, 9), axis=0, return_index=True)
    return units[np.sort(keep)]


def _hyperplane_normals(edges: np.ndarray) -> np.ndarray:
    """(C, 6) unit normals of the hyperplanes spanned by (C, 5, 6) edge sets (0 if not 5-D)."""
    # Generalised cross product: component j is the signed minor without column j.
    minors = np.stack(
        [(-1) ** j * np.linalg.det(np.delete(edges, j, axis=2)) for j in range(6)], axis=1
    )
    norms = np.linalg.norm(minors, axis=1, keepdims=True)
    scale = np.prod(np.linalg.norm(edges, axis=2), axis=1, keepdims=True)
    return np.where(norms > _SINGULAR_TOL * scale, minors / np.maximum(norms, 1e-300), 0.0)


# ----------------------------------------------------------------------------------------------
# Torque-budget force polytopes.


@functools.lru_cache(maxsize=32)
def _finger_face_tables(num_contacts: int, num_edges: int, num_joints: int) -> dict:
    """Index tables enumerating candidate vertices and rays of one finger's force polytope.

    A finger's forces live in R^{3c}; generator column ``c (k + 3) + j`` is cone edge j of
    contact c for j < k and object axis j - k otherwise. Each contact sits on a face of its
    cone (apex, edge ray, facet between adjacent edges, interior), spanned by 0..3
    generators. A vertex makes as many torque rows tight as its faces have dimensions D
    (D <= m); a ray needs a face combination whose torque map has a one-dimensional null
    space (D <= m + 1).

    Returns:
        {"by_dimension": {D: table}} where each table has "cols" (N, D) generator columns,
        "owner" (N, D, c) one-hot contacts of those columns and, for D <= m, "rows" (R, D)
        tight joint rows and "signs" (2^D, D) their torque signs.
    """
    k = num_edges
    per_contact = [()] + [(j,) for j in range(k)] + [(j, (j + 1) % k) for j in range(k)]
    per_contact.append((k, k + 1, k + 2))
    combos: dict[int, list[list[int]]] = {}
    for faces in itertools.product(per_contact, repeat=num_contacts):
        cols = [c * (k + 3) + j for c, face in enumerate(faces) for j in face]
        if 1 <= len(cols) <= num_joints + 1:
            combos.setdefault(len(cols), []).append(cols)
    by_dimension = {}
    for D, cols in sorted(combos.items()):
        cols = np.array(cols)
        table = {"cols": cols, "owner": (cols // (k + 3))[..., None] == np.arange(num_contacts)}
        if D <= num_joints:
            table["rows"] = np.array(list(itertools.combinations(range(num_joints), D)))
            table["signs"] = np.array(list(itertools.product((-1.0, 1.0), repeat=D)))
        by_dimension[D] = table
    return {"by_dimension": by_dimension}


def _torque_budget_polytopes(
    contacts: Sequence[GraspContacts],
    mu: float,
    characteristic_length: float,
    center_O: np.ndarray,
    num_edges: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertices and rays of every finger's wrench polytope G_i F_i for a batch of grasps.

    Returns:
        vertices (B, F, K, 6) (zero-padded; the origin is always included), rays (B, R, 6)
        unit recession directions (zero-padded, R may be 0) and edge wrenches (B, n, k, 6).
    """
    if len(contacts) == 0:
        raise ValueError("contacts is empty; give at least one grasp")
    first = contacts[0]
    for b, grasp in enumerate(contacts):
        if _structure_key(grasp) != _structure_key(first):
            raise ValueError(
                f"contacts[{b}] has (finger_index, joints per finger, t_O is None) = "
                f"{_structure_key(grasp)}, but contacts[0] has {_structure_key(first)}; a "
                "batch must share its contact structure"
            )
    per_finger = np.bincount(first.finger_index).max()
    if per_finger > _MAX_VERTEX_CONTACTS:
        raise ValueError(
            f"a finger has {per_finger} contacts; vertex enumeration handles at most "
            f"{_MAX_VERTEX_CONTACTS} per finger, use the LP functions (torque_budget_*_lp)"
        )
    mu = _check_mu(mu)
    k = _check_num_edges(num_edges)
    L = _check_length(characteristic_length)
    B, n = len(contacts), first.num_contacts
    centers = np.array(center_O, dtype=float)
    if centers.shape not in ((3,), (B, 3)) or not np.all(np.isfinite(centers)):
        raise ValueError(
            f"center_O must be a finite (3,) or ({B}, 3) array; got shape {centers.shape}"
        )
    centers = np.broadcast_to(centers, (B, 3))
    p = np.stack([g.p_O for g in contacts])
    normals = np.stack([g.n_O for g in contacts]).reshape(B * n, 3)
    t = None if first.t_O is None else np.stack([g.t_O for g in contacts]).reshape(B * n, 3)
    edges = friction_cone_edges(normals, mu, k, t).reshape(B, n, k, 3)
    halfspaces = _cone_halfspaces(normals, mu, k, t).reshape(B, n, k + 1, 3)
    G = _grasp_matrices(p, centers[:, None, :], L)  # (B, n, 6, 3)
    edge_wrenches = np.einsum("bcwx,bckx->bckw", G, edges)
    # Generators per contact: k cone edges, then the object axes (basis of the cone interior).
    generators = np.concatenate([edges, np.broadcast_to(np.eye(3), (B, n, 3, 3))], axis=2)

    vertices, rays = [], []
    for finger in range(first.num_fingers):
        idx = np.flatnonzero(first.finger_index == finger)
        if idx.size == 0:
            continue
        J = np.stack([[g.J[c] for c in idx] for g in contacts])  # (B, c, 3, m)
        tau = np.stack([g.tau_max[finger] for g in contacts])  # (B, m)
        finger_vertices, finger_rays = _finger_polytope(
            generators[:, idx], halfspaces[:, idx], J, tau, G[:, idx], k
        )
        vertices.append(finger_vertices)
        rays.append(finger_rays)
    K = max(v.shape[1] for v in vertices)
    vertices = np.stack([np.pad(v, ((0, 0), (0, K - v.shape[1]), (0, 0))) for v in vertices], 1)
    return vertices, np.concatenate(rays, axis=1), edge_wrenches


def _finger_polytope(
    generators: np.ndarray,
    halfspaces: np.ndarray,
    J: np.ndarray,
    tau: np.ndarray,
    G: np.ndarray,
    num_edges: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Wrench-space vertices (B, K, 6) and unit rays (B, R, 6) of one finger's G F.

    Args:
        generators: (B, c, k + 3, 3) cone edges and object axes per contact.
        halfspaces: (B, c, k + 1, 3) cone half-spaces a.f <= 0 per contact.
        J: (B, c, 3, m) contact Jacobians.
        tau: (B, m) torque limits.
        G: (B, c, 6, 3) grasp-matrix rows.
        num_edges: k.
    """
    B, c, _, m = J.shape
    tables = _finger_face_tables(c, num_edges, m)
    gen = generators.reshape(B, -1, 3)  # (B, C, 3)
    # Joint torques of unit weight on each generator: A[b, j, col] = (J_c^T g_col)_j.
    A = np.moveaxis(np.matmul(generators, J), 3, 1).reshape(B, m, -1)
    # Rays need a force in the cones with zero joint torque: with one contact only where J is
    # rank deficient, with several contacts always possible (internal forces).
    if c == 1:
        sigma = np.linalg.svd(J[:, 0], compute_uv=False)
        may_have_rays = sigma[:, -1] <= _SINGULAR_TOL * sigma[:, 0] if m >= 3 else np.ones(B, bool)
    else:
        may_have_rays = np.ones(B, dtype=bool)

    forces, valid = [np.zeros((B, 1, c, 3))], [np.ones((B, 1), dtype=bool)]
    ray_forces, ray_valid = [np.zeros((B, 0, c, 3))], [np.zeros((B, 0), dtype=bool)]
    for D, table in tables["by_dimension"].items():
        cols, owner = table["cols"], table["owner"]  # (N, D), (N, D, c)
        sel = gen[:, cols]  # (B, N, D, 3)
        if D <= m:
            rows, signs = table["rows"], table["signs"]
            M = A[:, rows[:, None, :, None], cols[None, :, None, :]]  # (B, R, N, D, D)
            hadamard = np.prod(np.linalg.norm(M, axis=-1), axis=-1)
            singular = np.abs(np.linalg.det(M)) <= _SINGULAR_TOL * hadamard
            M_inv = np.linalg.inv(np.where(singular[..., None, None], np.eye(D), M))
            rhs = signs[None, None] * tau[:, rows][:, :, None, :]  # (B, R, S, D)
            beta = (M_inv[:, :, None] * rhs[:, :, :, None, None, :]).sum(axis=-1)
            f = _weights_to_forces(beta, sel, owner)  # (B, R, S, N, c, 3)
            torque = (beta[..., None, :] * np.swapaxes(A[:, :, cols], 1, 2)[:, None, None]).sum(-1)
            ok = (
                ~singular[:, :, None, :]
                & _in_cones(f, halfspaces)
                & np.all(np.abs(torque) <= tau[:, None, None, None] * (1 + _FEASIBILITY_TOL), -1)
            )
            forces.append(f.reshape(B, -1, c, 3))
            valid.append(ok.reshape(B, -1))
        if D <= m + 1 and np.any(may_have_rays):
            # Rays: weights in the one-dimensional null space of the face's torque map.
            Mr = np.swapaxes(A[:, :, cols], 1, 2)  # (B, N, m, D)
            _, sigma, Vt = np.linalg.svd(Mr, full_matrices=True)
            scale = np.linalg.norm(A, axis=(1, 2))[:, None, None]
            rank = np.sum(sigma > _SINGULAR_TOL * scale, axis=-1)
            r = _weights_to_forces(Vt[:, :, -1, :], sel, owner)  # (B, N, c, 3)
            forward, backward = _in_cones(r, halfspaces), _in_cones(-r, halfspaces)
            ray_forces.append(np.where((backward & ~forward)[..., None, None], -r, r))
            ray_valid.append(may_have_rays[:, None] & (D - rank == 1) & (forward | backward))
    vertices = np.einsum("bcwx,bkcx->bkw", G, _compact(forces, valid, minimum=1))
    rays = np.einsum("bcwx,bkcx->bkw", G, _compact(ray_forces, ray_valid, minimum=0))
    norms = np.linalg.norm(rays, axis=-1, keepdims=True)
    return vertices, np.where(norms > _SINGULAR_TOL, rays / np.maximum(norms, 1e-300), 0.0)


def _weights_to_forces(beta: np.ndarray, sel: np.ndarray, owner: np.ndarray) -> np.ndarray:
    """Contact forces (B, ..., N, c, 3) from weights beta (B, ..., N, D) on generators.

    Args:
        beta: (B, ..., N, D) weights.
        sel: (B, N, D, 3) the generators they weigh.
        owner: (N, D, c) one-hot contact of each generator.
    """
    sel = sel.reshape(sel.shape[:1] + (1,) * (beta.ndim - 3) + sel.shape[1:])
    weighted = beta[..., None] * sel  # (B, ..., N, D, 3)
    return (weighted[..., None, :] * owner[..., None]).sum(axis=-3)


def _in_cones(f: np.ndarray, halfspaces: np.ndarray) -> np.ndarray:
    """Whether every contact force of (B, ..., c, 3) lies in its cone (B, c, k + 1, 3)."""
    B, c = halfspaces.shape[:2]
    flat = np.moveaxis(f.reshape(B, -1, c, 3), 2, 1)  # (B, c, P, 3)
    slack = np.matmul(flat, np.swapaxes(halfspaces, 2, 3))  # (B, c, P, k + 1)
    size = np.linalg.norm(flat, axis=-1)[..., None]
    return np.all(slack <= _FEASIBILITY_TOL * size, axis=(1, 3)).reshape(f.shape[:-2])


def _compact(values: list[np.ndarray], valid: list[np.ndarray], minimum: int) -> np.ndarray:
    """Concatenates (B, N_p, ...) candidates and keeps the valid ones, zero-padded per row."""
    values, valid = np.concatenate(values, axis=1), np.concatenate(valid, axis=1)
    count = max(minimum, int(valid.sum(axis=1).max(initial=0)))
    order = np.argsort(~valid, axis=1, kind="stable")[:, :count]
    trailing = (1,) * (values.ndim - 2)
    kept = np.take_along_axis(values, order.reshape(order.shape + trailing), axis=1)
    keep = np.take_along_axis(valid, order, axis=1).reshape(order.shape + trailing)
    return np.where(keep, kept, 0.0)


class _TorqueBudgetLp:
    """Support and ray-shooting LPs of one grasp's torque-budget wrench set.

    Forces are non-negative cone-edge weights alpha with wrench E alpha, E (6, n k). The
    support program's cost and the ray-shooting program's equality are re-aimed per call.
    """

    def __init__(
        self,
        contacts: GraspContacts,
        mu: float,
        characteristic_length: float,
        center_O: np.ndarray,
        num_edges: int,
    ) -> None:
        edges = friction_cone_edges(contacts.n_O, mu, num_edges, contacts.t_O)
        G = grasp_matrix_rows(contacts.p_O, center_O, characteristic_length)
        self.edge_wrenches = np.einsum("cwx,ckx->ckw", G, edges)
        self._E = self.edge_wrenches.reshape(-1, 6).T
        self._support_prog, self._support_alpha = self._new_program(contacts, edges)
        self._cost = self._support_prog.AddLinearCost(
            np.zeros(self._support_alpha.size), 0.0, self._support_alpha
        )
        # Ray shooting: maximise t subject to E alpha = t u.
        self._shot_prog, shot_alpha = self._new_program(contacts, edges)
        t = self._shot_prog.NewContinuousVariables(1, "t")
        self._shot_prog.AddLinearCost([-1.0], 0.0, t)
        self._shot_vars = np.concatenate([shot_alpha, t])
        self._shot = self._shot_prog.AddLinearEqualityConstraint(
            np.hstack([self._E, np.zeros((6, 1))]), np.zeros(6), self._shot_vars
        )

    @staticmethod
    def _new_program(
        contacts: GraspContacts, edges: np.ndarray
    ) -> tuple[MathematicalProgram, np.ndarray]:
        """A program with edge weights alpha >= 0 and every finger's torque limits."""
        prog = MathematicalProgram()
        alpha = prog.NewContinuousVariables(contacts.num_contacts, edges.shape[1], "alpha")
        prog.AddBoundingBoxConstraint(0.0, np.inf, alpha.reshape(-1))
        for finger, tau in enumerate(contacts.tau_max):
            idx = np.flatnonzero(contacts.finger_index == finger)
            if idx.size:
                A = np.hstack([contacts.J[c].T @ edges[c].T for c in idx])  # (m, |idx| k)
                prog.AddLinearConstraint(A, -tau, tau, alpha[idx].reshape(-1))
        return prog, alpha.reshape(-1)

    def support(self, d: np.ndarray) -> tuple[float, np.ndarray]:
        """Maximum of d.w over the wrench set, and the maximising wrench (nan if unbounded)."""
        self._cost.evaluator().UpdateCoefficients(-(self._E.T @ d), 0.0)
        result = self._solve(self._support_prog, "support", d)
        if result is None:
            return np.inf, np.full(6, np.nan)
        return -result.get_optimal_cost(), self._E @ result.GetSolution(self._support_alpha)

    def ray_shot_normal(self, u: np.ndarray) -> np.ndarray | None:
        """Unit outward normal of W where the ray along u leaves it (None if it never does).

        The multipliers of E alpha = t u form a supporting hyperplane at the exit point; the
        simplex solver returns a vertex of the dual, i.e. a facet normal.
        """
        self._shot.evaluator().UpdateCoefficients(np.hstack([self._E, -u[:, None]]), np.zeros(6))
        result = self._solve(self._shot_prog, "ray-shooting", u)
        if result is None:
            return None
        normal = result.GetDualSolution(self._shot)
        alignment = normal @ u
        if abs(alignment) <= _SINGULAR_TOL * np.linalg.norm(normal):
            return None
        return normal * np.sign(alignment) / np.linalg.norm(normal)

    @staticmethod
    def _solve(prog: MathematicalProgram, name: str, direction: np.ndarray):
        """Solves prog; None if unbounded, and raises on any other failure."""
        result = Solve(prog)
        if result.is_success():
            return result
        if result.get_solution_result() in (
            SolutionResult.kUnbounded,
            SolutionResult.kInfeasibleOrUnbounded,
            SolutionResult.kDualInfeasible,
        ):
            return None
        raise RuntimeError(
            f"{result.get_solver_id().name()} failed on the {name} LP for direction "
            f"{direction.tolist()}: {result.get_solution_result()}"
        )


# ----------------------------------------------------------------------------------------------
# Support functions and their minimum over unit directions.


def _support(
    vertices: np.ndarray, rays: np.ndarray | None, directions: np.ndarray, points: bool = False
) -> tuple[np.ndarray, np.ndarray] | np.ndarray:
    """Support function of a Minkowski sum of polytopes (plus recession rays).

    Args:
        vertices: (B, F, K, 6) vertices of each summand (the origin among them).
        rays: (B, R, 6) unit rays of the sum, or None.
        directions: (M, 6) shared or (B, M, 6) per-grasp directions.
        points: Also return the maximising points.

    Returns:
        h (B, M), +inf along directions with a positive ray component; with ``points``, also
        the support points (B, M, 6) (nan where h is infinite).
    """
    if directions.ndim == 2:
        products = np.matmul(directions, np.swapaxes(vertices, -1, -2))  # (B, F, M, K)
    else:
        products = np.matmul(directions[:, None], np.swapaxes(vertices, -1, -2))
    if points:
        best = products.argmax(axis=-1)  # (B, F, M)
        h = np.take_along_axis(products, best[..., None], axis=-1)[..., 0].sum(axis=1)
    else:
        h = products.max(axis=-1).sum(axis=1)
    if rays is not None and rays.shape[1] > 0:
        if directions.ndim == 2:
            ray_products = rays @ directions.T
        else:
            ray_products = np.einsum("brx,bmx->brm", rays, directions)
        unbounded = np.any(ray_products > _FEASIBILITY_TOL, axis=1)
        h = np.where(unbounded, np.inf, h)
    else:
        unbounded = np.zeros(h.shape, dtype=bool)
    if not points:
        return h
    support = np.take_along_axis(vertices, best[..., None], axis=2).sum(axis=1)  # (B, M, 6)
    return h, np.where(unbounded[..., None], np.nan, support)


def _quality_from_vertices(
    vertices: np.ndarray,
    rays: np.ndarray | None,
    edge_wrenches: np.ndarray,
    search: DirectionSearch,
) -> np.ndarray:
    """Minimum of a Minkowski sum's support function over unit directions, for B grasps.

    Coarse: h at the fixed directions picks ``num_starts`` starts. Then ``num_shots`` rounds
    of ray shooting from each: minimise h over the plane d.u = 1 (the LP dual of "how far
    along u does W reach"); the solution scaled to unit length has a value no larger than
    h(u) and is the normal of the facet of W that the ray crosses. Every candidate is scored
    with the exact support function, so the result is an upper bound on the exact epsilon that
    equals it (to about 1e-9) when a shot lands on the closest facet. Grasps are processed in
    chunks that bound the memory.

    Args:
        vertices: (B, F, K, 6) vertices of each summand, the origin first.
        rays: (B, R, 6) unit rays of the sum, or None.
        edge_wrenches: (B, n, k, 6) cone-edge wrenches, for the rank test.
        search: Search settings.

    Returns:
        (B,) epsilons, 0 where not force closure.
    """
    B, F, K, _ = vertices.shape
    coarse = search.directions()
    chunk = max(1, int(4e6 // (F * K * max(coarse.shape[0], 40 * search.num_starts))))
    epsilon = []
    for i in range(0, B, chunk):
        v, r = vertices[i : i + chunk], None if rays is None else rays[i : i + chunk]
        h = _support(v, r, coarse)
        starts = _distinct_starts(h, coarse, search.num_starts)
        u = coarse[starts]  # (b, S, 6)
        best = np.take_along_axis(h, starts, axis=1)
        scale = np.abs(v).max(axis=(1, 2, 3)) + 1e-300
        # A coarse direction with h <= 0 already proves "not force closure" (epsilon 0 below);
        # shots could only lower h further, so only the other grasps are refined.
        open_ = best.min(axis=1) > 0.0
        if open_.any():
            v_open, r_open = v[open_], None if r is None else r[open_]
            u_open, best_open = u[open_], best[open_]
            for shot_index in range(search.num_shots):
                shot = _ray_shot(v_open, r_open, _tilted(u_open, search, shot_index), scale[open_])
                h_shot = _support(v_open, r_open, shot)
                improved = h_shot < best_open
                u_open = np.where(improved[..., None], shot, u_open)
                best_open = np.where(improved, h_shot, best_open)
            best[open_] = best_open
        epsilon.append(best.min(axis=1))
    return _epsilon_or_zero(np.concatenate(epsilon), edge_wrenches)


def _tilted(u: np.ndarray, search: DirectionSearch, shot_index: int) -> np.ndarray:
    """Rays (..., S, 6) for a shot: the directions u tilted by about 0.01 rad.

    A ray through a lower-dimensional face of W (as from a symmetric start such as an axis)
    has a whole face of optimal normals, whose centre (the interior-point answer) is not a
    facet normal; a slightly tilted, generic ray hits the interior of a facet.
    """
    tilt = 1e-2 * np.random.default_rng([search.seed, 1, shot_index]).standard_normal(
        (search.num_starts, 6)
    )
    ray = u + tilt - np.sum(tilt * u, axis=-1, keepdims=True) * u
    return ray / np.linalg.norm(ray, axis=-1, keepdims=True)


def _distinct_starts(h: np.ndarray, directions: np.ndarray, num_starts: int) -> np.ndarray:
    """Indices (B, S) of the lowest coarse values, skipping directions within 60 degrees of a
    better chosen one (they usually lead to the same facet) while enough candidates remain."""
    pool = np.argsort(h, axis=1)[:, : 8 * num_starts]  # (B, P)
    cosine = np.einsum("bpx,bqx->bpq", directions[pool], directions[pool])
    chosen = np.zeros(pool.shape, dtype=bool)
    chosen[:, 0] = True
    for _ in range(1, num_starts):
        near = np.any(chosen[:, None, :] & (cosine > 0.5), axis=2)
        free = ~chosen & ~near
        # Fall back to the next unchosen candidate where every remaining one is near.
        pick = np.where(free.any(axis=1), free.argmax(axis=1), (~chosen).argmax(axis=1))
        chosen[np.arange(pool.shape[0]), pick] = True
    order = np.argsort(~chosen, axis=1, kind="stable")[:, :num_starts]
    return np.take_along_axis(pool, order, axis=1)


def _epsilon_or_zero(epsilon: np.ndarray, edge_wrenches: np.ndarray) -> np.ndarray:
    """Zeroes epsilons of grasps that are not force closure (flat or origin not inside)."""
    flat = edge_wrenches.reshape(edge_wrenches.shape[0], -1, 6)
    scale = np.abs(flat).max(axis=(1, 2))
    # Rank 6 test on the 6 x 6 Gram matrix, whose eigenvalues are the squared singular values:
    # sigma_min > 1e-7 sigma_max, about the finest ratio the Gram matrix resolves.
    eigenvalues = np.linalg.eigvalsh(np.matmul(np.swapaxes(flat, 1, 2), flat))
    full_rank = eigenvalues[:, 0] > 1e-14 * eigenvalues[:, -1]
    return np.where(full_rank & (epsilon > _FEASIBILITY_TOL * scale), epsilon, 0.0)


def _ray_shot(
    vertices: np.ndarray, rays: np.ndarray | None, u: np.ndarray, scale: np.ndarray
) -> np.ndarray:
    """Unit directions (B, S, 6) solving min_{d.u = 1} h(d) (ray shooting along u).

    The LP min sum_f z_f subject to v.d <= z_f for every vertex v of summand f and r.d <= 0
    for every ray r, with d = u + Q^T y, is solved by a batched infeasible-start Mehrotra
    predictor-corrector interior-point method (``_RayShotLp``). It is bounded below by 0
    because every summand has the origin as a vertex.
    """
    B, S, _ = u.shape
    u = u.reshape(B * S, 6)
    # Rows 1..5 of the Householder reflection taking u to -+e_0: an orthonormal basis (L, 5, 6)
    # of the plane orthogonal to u.
    v = u + np.where(u[:, :1] < 0, -1.0, 1.0) * np.eye(6)[0]
    Q = np.eye(6)[1:] - 2.0 * v[:, 1:, None] * v[:, None, :] / np.sum(v * v, axis=1)[:, None, None]
    V = np.repeat(vertices, S, axis=0)
    R = np.repeat(np.zeros((B, 0, 6)) if rays is None else rays, S, axis=0)
    lp = _RayShotLp(V, R, u, Q, np.repeat(scale, S)[:, None])
    # Most LPs bring their duality gap and infeasibility below 1e-11 of the wrench scale in 9
    # to 16 iterations and then leave the batch; the few that stall at the floors stop at 40.
    y, active = np.zeros((B * S, 5)), np.arange(B * S)
    for _ in range(40):
        done = lp.converged()
        y[active[done]] = lp.y[done]
        if done.all():
            break
        if done.any():
            lp, active = lp.subset(~done), active[~done]
        lp.step()
    else:
        y[active] = lp.y
    d = u + np.matmul(y[:, None, :], Q)[:, 0]
    return (d / np.linalg.norm(d, axis=1, keepdims=True)).reshape(B, S, 6)


class _RayShotLp:
    """L ray-shooting LPs in x = (y, z), rows a.y - z_f <= b (vertices), a.y <= b (rays).

    Vertex rows have a = Q v, b = -v.u; ray rows a = Q r, b = -r.u; the a are stored as
    (L, 5, rows). The 5 + F variable normal equations shrink to 5 x 5 once the diagonal z
    block is eliminated.
    """

    _FLOOR = 1e-13  # Keeps the barrier weights lam / s finite once converged.

    def __init__(
        self, V: np.ndarray, R: np.ndarray, u: np.ndarray, Q: np.ndarray, scale: np.ndarray
    ) -> None:
        L, F, K, _ = V.shape
        self.F, self.K, self.scale = F, K, scale
        V = V.reshape(L, F * K, 6)
        self.a_v, self.a_r = np.matmul(Q, np.swapaxes(V, 1, 2)), np.matmul(Q, np.swapaxes(R, 1, 2))
        self.b_v = -np.matmul(V, u[:, :, None])[..., 0]
        self.b_r = -np.matmul(R, u[:, :, None])[..., 0]
        self.y = np.zeros((L, 5))
        self.z = (-self.b_v).reshape(L, F, K).max(axis=-1) + scale
        self.s_v, self.s_r = self.b_v + np.repeat(self.z, K, axis=1), np.maximum(self.b_r, scale)
        self.lam_v, self.lam_r = np.full(self.s_v.shape, 1.0 / K), np.full(self.s_r.shape, 1 / K)
        self._cached_residuals = None

    def _per_summand_sum(self, w: np.ndarray) -> np.ndarray:  # (..., F K) -> (..., F)
        return w.reshape(w.shape[:-1] + (self.F, self.K)).sum(axis=-1)

    def _a_times(self, y: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return (
            np.einsum("lj,ljn->ln", y, self.a_v) - np.repeat(z, self.K, axis=1),
            np.einsum("lj,ljn->ln", y, self.a_r),
        )

    def _residuals(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Primal residuals of the vertex and ray rows, and the duality gaps (cached)."""
        if self._cached_residuals is None:
            Ax_v, Ax_r = self._a_times(self.y, self.z)
            gap = (self.s_v * self.lam_v).sum(axis=1) + (self.s_r * self.lam_r).sum(axis=1)
            self._cached_residuals = (Ax_v + self.s_v - self.b_v, Ax_r + self.s_r - self.b_r, gap)
        return self._cached_residuals

    def converged(self) -> np.ndarray:
        """(L,) whether each LP's duality gap and infeasibility are below 1e-11 of its scale."""
        r_pv, r_pr, gap = self._residuals()
        infeasibility = np.maximum(
            np.abs(r_pv).max(axis=1, initial=0.0), np.abs(r_pr).max(axis=1, initial=0.0)
        )
        return np.maximum(gap, infeasibility) <= 1e-11 * self.scale[:, 0]

    def subset(self, keep: np.ndarray) -> _RayShotLp:
        """The LPs selected by the boolean mask ``keep``, in their current state."""
        part = object.__new__(_RayShotLp)
        part.F, part.K, part._cached_residuals = self.F, self.K, None
        for name in ("scale", "a_v", "a_r", "b_v", "b_r", "y", "z", "s_v", "s_r", "lam_v"):
            setattr(part, name, getattr(self, name)[keep])
        part.lam_r = self.lam_r[keep]
        return part

    def step(self) -> None:
        """One predictor-corrector step."""
        a_v, a_r, lam_v, lam_r, s_v, s_r = (
            self.a_v,
            self.a_r,
            self.lam_v,
            self.lam_r,
            self.s_v,
            self.s_r,
        )
        r_pv, r_pr, gap = self._residuals()
        r_y = np.einsum("ljn,ln->lj", a_v, lam_v) + np.einsum("ljn,ln->lj", a_r, lam_r)
        r_z = 1.0 - self._per_summand_sum(lam_v)  # Dual residuals of c + A^T lam = 0.
        num_rows = s_v.shape[1] + s_r.shape[1]
        mu = gap[:, None] / num_rows
        D_v, D_r = lam_v / s_v, lam_r / s_r
        Da_v, Da_r = a_v * D_v[:, None, :], a_r * D_r[:, None, :]
        M_yz = -self._per_summand_sum(Da_v)  # (L, 5, F)
        M_zz = self._per_summand_sum(D_v)  # (L, F)
        schur = (
            np.matmul(Da_v, np.swapaxes(a_v, 1, 2))
            + np.matmul(Da_r, np.swapaxes(a_r, 1, 2))
            - np.matmul(M_yz / M_zz[:, None, :], np.swapaxes(M_yz, 1, 2))
        )
        schur += 1e-14 * np.trace(schur, axis1=1, axis2=2)[:, None, None] * np.eye(5)

        def direction(rc_v: np.ndarray, rc_r: np.ndarray) -> tuple[np.ndarray, ...]:
            w_v, w_r = (rc_v + lam_v * r_pv) / s_v, (rc_r + lam_r * r_pr) / s_r
            rhs_z = self._per_summand_sum(w_v) - r_z
            rhs = (
                -r_y
                - np.einsum("ljn,ln->lj", a_v, w_v)
                - np.einsum("ljn,ln->lj", a_r, w_r)
                - (M_yz * (rhs_z / M_zz)[:, None]).sum(axis=-1)
            )
            dy = np.linalg.solve(schur, rhs[..., None])[..., 0]
            dz = (rhs_z - (M_yz * dy[..., None]).sum(axis=1)) / M_zz
            Ad_v, Ad_r = self._a_times(dy, dz)
            ds_v, ds_r = -r_pv - Ad_v, -r_pr - Ad_r
            return dy, dz, ds_v, ds_r, (rc_v - lam_v * ds_v) / s_v, (rc_r - lam_r * ds_r) / s_r

        dy, dz, ds_v, ds_r, dl_v, dl_r = direction(-lam_v * s_v, -lam_r * s_r)  # Predictor.
        step_s = _max_step([(s_v, ds_v), (s_r, ds_r)])
        step_l = _max_step([(lam_v, dl_v), (lam_r, dl_r)])
        gap_affine = ((s_v + step_s * ds_v) * (lam_v + step_l * dl_v)).sum(axis=1) + (
            (s_r + step_s * ds_r) * (lam_r + step_l * dl_r)
        ).sum(axis=1)
        target = (gap_affine[:, None] / num_rows / mu) ** 3 * mu
        dy, dz, ds_v, ds_r, dl_v, dl_r = direction(  # Centring corrector.
            target - lam_v * s_v - ds_v * dl_v, target - lam_r * s_r - ds_r * dl_r
        )
        step_s = 0.99 * _max_step([(s_v, ds_v), (s_r, ds_r)])
        step_l = 0.99 * _max_step([(lam_v, dl_v), (lam_r, dl_r)])
        ok = (np.isfinite(dy).all(axis=1) & np.isfinite(dz).all(axis=1))[:, None]
        floor = self._FLOOR * self.scale
        self._cached_residuals = None
        self.y = np.where(ok, self.y + step_s * dy, self.y)
        self.z = np.where(ok, self.z + step_s * dz, self.z)
        self.s_v = np.where(ok, np.maximum(s_v + step_s * ds_v, floor), s_v)
        self.s_r = np.where(ok, np.maximum(s_r + step_s * ds_r, floor), s_r)
        self.lam_v = np.where(ok, np.maximum(lam_v + step_l * dl_v, self._FLOOR), lam_v)
        self.lam_r = np.where(ok, np.maximum(lam_r + step_l * dl_r, self._FLOOR), lam_r)


def _max_step(pairs: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """Largest step (L, 1) in (0, 1] keeping every v + step dv >= 0, for v > 0."""
    worst = np.ones((pairs[0][0].shape[0], 1))
    for v, dv in pairs:
        if v.shape[1]:
            worst = np.maximum(worst, (-dv / v).max(axis=1, keepdims=True))
    return 1.0 / worst
