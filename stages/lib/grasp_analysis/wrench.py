"""Grasp wrench spaces and their quality measures (003_8709bef79e5a823a.txt, "grasp quality";
Ferrari and Canny's epsilon), with Qhull through scipy.

A contact i at p_i with inward normal n_i (the direction its force pushes the object) and
friction mu_i transmits forces in the cone {f : |f_t| <= mu f_n}. With unit normal force the
cone's section is a disc; the m-edge pyramid inscribed in it has edges
f_ik = n_i + mu_i (cos(2 pi k/m) t1 + sin(2 pi k/m) t2). Each force gives the object the
wrench w = (f, (p_i - c) x f / L), torques divided by a length L (the object's largest radius,
as GraspIt does), so that force and torque have the same units.

- L1 (the hull of the union of every edge wrench): the sum of the normal forces is at most 1.
- L-infinity (the Minkowski sum of each contact's hull with the origin): each normal force is
  at most 1.
- epsilon: the radius of the largest ball about the origin inside the hull (the smallest
  offset of a facet); 0, and no force closure, when the origin is not strictly inside or the
  wrenches do not span the six dimensions (two contacts, coplanar sets: no crash).
- the exact cone: the support function of contact i's unit-normal-force cone is closed form,
  h_i(u) = max(0, g_n + mu |g_t|) with g = G_i^T u, so the exact L1 epsilon is
  min over unit u of h(u) = max_i h_i(u). The hull of a fine pyramid is no way to it (its
  facets grow as m^3: 190 000 at m = 64 for four contacts), so h is minimised on the unit
  sphere directly: min t subject to g_n,i + mu |g_t,i| <= t and |u| = 1 (SLSQP, |g_t|
  smoothed by 1e-12), started from the inscribed pyramid hull's nearest facet normals. Every
  h(u) is an upper bound of epsilon and the inscribed pyramid's epsilon a lower bound; the
  local solves stop at a relative tolerance ``tol`` on t.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stages.lib.geometry.so3 import tangent_basis

#: wrench sets thinner than this (relative singular value) are degenerate
RANK_TOL = 1e-9


def pyramid_edges(normals: np.ndarray, mu: np.ndarray, m: int, scale: float = 1.0
                  ) -> np.ndarray:
    """(N, m, 3) edges of unit normal force; ``scale`` stretches the tangential part (the
    circumscribed pyramid: 1/cos(pi/m))."""
    n = np.asarray(normals, dtype=float)
    tb = tangent_basis(n)
    t1, t2 = tb[..., 0, :], tb[..., 1, :]
    th = 2 * np.pi * np.arange(m) / m
    tang = np.cos(th)[None, :, None] * t1[:, None, :] + np.sin(th)[None, :, None] * t2[:, None, :]
    return n[:, None, :] + (scale * np.asarray(mu, dtype=float))[:, None, None] * tang


def wrench_maps(points: np.ndarray, centre: np.ndarray, length: float) -> np.ndarray:
    """G_i (N, 6, 3): force on the object at p_i -> (force, torque about c / L)."""
    r = (np.asarray(points, dtype=float) - centre) / length
    N = len(r)
    G = np.zeros((N, 6, 3))
    G[:, :3] = np.eye(3)
    G[:, 3, 1], G[:, 3, 2] = -r[:, 2], r[:, 1]
    G[:, 4, 0], G[:, 4, 2] = r[:, 2], -r[:, 0]
    G[:, 5, 0], G[:, 5, 1] = -r[:, 1], r[:, 0]
    return G


def wrenches(G: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """(N, m, 6) wrench of each edge force."""
    return np.einsum("nab,nkb->nka", G, edges)


#: facet normals kept (nearest first) as starts: the exact cone's minimiser is near the
#: inscribed pyramid's nearest facets (a few starts), the L-infinity one less so (all of them)
DIRECTIONS = 40
STARTS = 4


@dataclass
class HullQuality:
    epsilon: float
    volume: float
    force_closure: bool
    directions: np.ndarray | None = None  # unit normals of the nearest facets, nearest first


def _degenerate() -> HullQuality:
    return HullQuality(0.0, 0.0, False, None)


def hull_quality(points: np.ndarray) -> HullQuality:
    """epsilon, volume and force closure of the convex hull of ``points`` (K, 6)."""
    from scipy.spatial import ConvexHull, QhullError

    P = np.asarray(points, dtype=float)
    if len(P) < 7:
        return _degenerate()
    sv = np.linalg.svd(P - P.mean(axis=0), compute_uv=False)
    if sv[-1] <= RANK_TOL * max(sv[0], 1e-300):
        return _degenerate()
    hull = None
    # Without merging (Q0) first, then joggled (QJ): in six dimensions Q0 is ~1.4x faster
    # than QJ and ~3x faster than Qhull's default merging; where Q0 meets a precision error
    # (it raises one rather than merge) the joggle retries, its offsets ~1e-11 relative off.
    for options in ("Q0", "QJ"):
        try:
            hull = ConvexHull(P, qhull_options=options)
            break
        except (QhullError, ValueError):
            continue
    if hull is None:
        return _degenerate()
    # facets: normal . x + offset <= 0 inside, unit normals; the origin's distance to each
    dist = -hull.equations[:, -1]
    # stable: equal distances (symmetric grasps) keep Qhull's facet order on any CPU, where
    # numpy's default sort orders ties by its SIMD kernel
    order = np.argsort(dist, kind="stable")
    eps = float(dist[order[0]])
    scale = float(np.abs(P).max())
    if eps <= 1e-12 * max(scale, 1e-300):
        return HullQuality(0.0, float(hull.volume), False, None)
    return HullQuality(eps, float(hull.volume), True,
                       hull.equations[order[:DIRECTIONS], :-1].copy())


def l1_quality(W: np.ndarray) -> HullQuality:
    return hull_quality(W.reshape(-1, 6))


def minkowski_points(W: np.ndarray) -> np.ndarray:
    """Vertices of the Minkowski sum over contacts of conv({0} U W_i): contact by contact,
    keeping only the hull's vertices once the partial sum spans six dimensions."""
    from scipy.spatial import ConvexHull, QhullError

    S = np.zeros((1, 6))
    for Wi in W:
        Ci = np.vstack([np.zeros((1, 6)), Wi])
        S = (S[:, None, :] + Ci[None, :, :]).reshape(-1, 6)
        if len(S) > 7:
            sv = np.linalg.svd(S - S.mean(axis=0), compute_uv=False)
            if sv[-1] > RANK_TOL * sv[0]:
                try:
                    S = S[ConvexHull(S).vertices]
                except (QhullError, ValueError):
                    pass
    return S


def linf_quality(W: np.ndarray) -> HullQuality:
    """The L-infinity wrench space through its exact hull (epsilon and volume). The sum has
    (m + 1)^N points; even pruned contact by contact this takes seconds for four contacts, so
    the per-frame analysis uses :func:`linf_epsilon` instead."""
    return hull_quality(minkowski_points(W))


def linf_support(W: np.ndarray, u: np.ndarray) -> float:
    """h(u) = sum_i max(0, max_k w_ik . u): the support function of the Minkowski sum."""
    return float(np.maximum(0.0, (W @ u).max(axis=1)).sum())


def linf_epsilon(W: np.ndarray, starts: np.ndarray | None, tol: float = 1e-6) -> float:
    """The L-infinity epsilon, min over unit u of the Minkowski sum's support function, by
    local solves on the sphere (min t subject to sum_i s_i <= t, s_i >= w_ik . u, s_i >= 0,
    |u| = 1; SLSQP) from ``starts`` (the L1 hull's nearest facet normals: the L1 space lies
    inside the L-infinity one, whose epsilon is at least the L1 epsilon). 0 without force
    closure."""
    from scipy.optimize import minimize

    if starts is None:
        return 0.0
    N, m, _ = W.shape
    Wf = W.reshape(-1, 6)
    rows = np.repeat(np.arange(N), m)
    # inequality rows on z = (u, s, t): s_i - w_ik . u >= 0, s_i >= 0, t - sum s >= 0
    A = np.zeros((N * m + N + 1, 6 + N + 1))
    A[:N * m, :6] = -Wf
    A[np.arange(N * m), 6 + rows] = 1.0
    A[N * m + np.arange(N), 6 + np.arange(N)] = 1.0
    A[-1, 6:6 + N] = -1.0
    A[-1, -1] = 1.0
    best = np.inf
    for u0 in starts:
        s0 = np.maximum(0.0, (W @ u0).max(axis=1))
        z0 = np.concatenate([u0, s0, [s0.sum()]])
        res = minimize(lambda z: z[-1], z0, jac=lambda z: np.eye(len(z0))[-1], method="SLSQP",
                       constraints=[{"type": "ineq", "fun": lambda z: A @ z,
                                     "jac": lambda z: A},
                                    {"type": "eq", "fun": lambda z: z[:6] @ z[:6] - 1.0,
                                     "jac": lambda z: np.concatenate([2 * z[:6],
                                                                      np.zeros(N + 1)])}],
                       options={"ftol": tol * max(z0[-1], 1e-12), "maxiter": 100})
        u = res.x[:6] / np.linalg.norm(res.x[:6])
        best = min(best, linf_support(W, u), linf_support(W, u0))
    return float(best)


def support(G: np.ndarray, normals: np.ndarray, mu: np.ndarray, u: np.ndarray) -> float:
    """h(u) = max_i max(0, g_n + mu |g_t|), g = G_i^T u: the support function of the union of
    the exact unit-normal-force cones."""
    g = np.einsum("nab,a->nb", G, u)
    gn = np.einsum("nb,nb->n", g, normals)
    gt = np.linalg.norm(g - gn[:, None] * normals, axis=1)
    return float(max(0.0, np.max(gn + mu * gt)))


@dataclass
class ExactEpsilon:
    epsilon: float  # the smallest h found on the unit sphere
    lower: float  # the inscribed pyramid's epsilon
    direction: np.ndarray | None = None


def _local_min(G: np.ndarray, normals: np.ndarray, mu: np.ndarray, u0: np.ndarray,
               tol: float) -> np.ndarray:
    from scipy.optimize import minimize

    P = np.eye(3)[None] - normals[:, :, None] * normals[:, None, :]  # tangential projectors

    def parts(u):
        g = np.einsum("nba,b->na", G, u)  # G_i^T u
        gn = np.einsum("na,na->n", g, normals)
        gt = np.einsum("nab,nb->na", P, g)
        r = np.sqrt(np.einsum("na,na->n", gt, gt) + 1e-24)
        return g, gn, gt, r

    def cons(z):
        _, gn, _, r = parts(z[:6])
        return z[6] - (gn + mu * r)

    def cons_jac(z):
        _, _, gt, r = parts(z[:6])
        d_g = normals + (mu / r)[:, None] * gt  # d (gn + mu r) / d g
        du = -np.einsum("nba,na->nb", G, d_g)
        return np.hstack([du, np.ones((len(du), 1))])

    z0 = np.append(u0, support(G, normals, mu, u0))
    res = minimize(lambda z: z[6], z0, jac=lambda z: np.eye(7)[6], method="SLSQP",
                   constraints=[{"type": "ineq", "fun": cons, "jac": cons_jac},
                                {"type": "eq", "fun": lambda z: z[:6] @ z[:6] - 1.0,
                                 "jac": lambda z: np.append(2 * z[:6], 0.0)}],
                   options={"ftol": tol * max(z0[6], 1e-12) * 1e-2, "maxiter": 100})
    u = res.x[:6]
    return u / np.linalg.norm(u)


def exact_epsilon(G: np.ndarray, normals: np.ndarray, mu: np.ndarray, tol: float = 1e-4,
                  inner: HullQuality | None = None, m: int = 8) -> ExactEpsilon:
    """The L1 epsilon of the exact cones; ``inner`` is the hull quality of the inscribed
    m-edge pyramid when already computed (its facets give the starts)."""
    mu = np.asarray(mu, dtype=float)
    if inner is None:
        inner = l1_quality(wrenches(G, pyramid_edges(normals, mu, m)))
    if not inner.force_closure:
        # the exact cones may still close a grasp the pyramid does not: try the
        # circumscribed pyramid's facets
        outer = l1_quality(wrenches(G, pyramid_edges(normals, mu, m, 1.0 / np.cos(np.pi / m))))
        if not outer.force_closure:
            return ExactEpsilon(0.0, 0.0, None)
        starts = outer.directions
    else:
        starts = inner.directions
    best, best_u = np.inf, None
    for u0 in starts[:STARTS]:
        u = _local_min(G, normals, mu, u0, tol)
        for cand in (u, u0):
            h = support(G, normals, mu, cand)
            if h < best:
                best, best_u = h, cand
    if best <= 0.0:
        return ExactEpsilon(0.0, 0.0, None)
    return ExactEpsilon(float(best), inner.epsilon, best_u)
