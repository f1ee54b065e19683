"""Automatic initial contacts: N points on the object's surface, at the task's start pose,
that maximise the grasp's epsilon (Ferrari and Canny's L1 quality: the largest ball about the
origin inside the hull of the contacts' unit-normal-force wrenches), subject to

- reach: each contact's outward normal lies within ``approach_deg`` of the direction from the
  object's centre towards the palm's plane (90 degrees: the palm's half-space), so a finger
  coming from the palm can push there; not only at the start but at every frame of the
  commanded path, with the contact carried along on the object (a contact that the motion
  turns to the far side of the object is one no finger keeps: a flip about x leaves only the
  faces the axis pierces);
- the table: a fingertip of radius r resting on the contact clears the table by
  ``table_clearance``, along the path too;
- separation: every two contacts are more than 2 r apart (two fingertips side by side);
- an edge margin: a contact is at least ``edge_margin`` from an edge of the surface (where
  the normal jumps, as at a box's edges): the point that far inside along the normal still
  projects back onto the contact. On a thin object (a pencil) the margin is at most half the
  object's inner radius.

The environment contacts the task declares (an object resting on the table) are part of the
grasp, as in the grasp-quality stage. The search works on surface samples: from each of
several seeded random feasible sets, coordinate ascent replaces one contact at a time by the
best of a pool of samples (random ones and the current contact's neighbours), then a pattern
search moves each contact along the surface in shrinking steps. The ascent scores a set by the
inscribed m-edge pyramid's epsilon (one Qhull hull, about a millisecond); the best distinct
sets are then judged by the exact cone's epsilon (what the grasp-quality stage reports) and
the best of those is chosen. A set without force closure scores below every closed one, by
how far its best pair of contacts is from pinching along the line between them, so the
ascent still has a direction where closure is rare.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from stages.lib.geometry import so3
from stages.lib.geometry.shapes import Shape
from stages.lib.grasp_analysis.wrench import exact_epsilon, l1_quality, pyramid_edges, wrench_maps, wrenches
from stages.lib.tasks.model import base_pose, start_quat


@dataclass
class Grasp:
    """The start pose and everything else the quality of a set of contacts depends on."""

    shape: Shape
    pos: np.ndarray  # (3,) object centre at the start (world)
    quat: np.ndarray  # (4,) object orientation at the start (x, y, z, w)
    mu: float  # hand-object friction
    palm_pos: np.ndarray  # (3,) the palm frame's origin (world)
    palm_normal: np.ndarray  # (3,) the palm frame's z axis (world)
    env_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # world, active
    env_mu: float = 1.0
    table_height: float | None = None
    edges: int = 8
    #: the commanded path (K, 3) and (K, 4), its first frame the start; None: the start only
    path_pos: np.ndarray | None = None
    path_quat: np.ndarray | None = None

    @classmethod
    def from_task(cls, task: dict, shape: Shape, edges: int = 8,
                  path: tuple[np.ndarray, np.ndarray] | None = None) -> "Grasp":
        """The task's start pose, friction, palm and table, and the commanded path (the
        motion stage's goal positions and orientations); its environment contacts count
        where they start on the table (within a millimetre), as the floating plan has them."""
        pos = np.asarray(task["start"]["pos"], dtype=float)
        quat = start_quat(task["start"])
        palm_pos, palm_quat = base_pose(task["base"])
        env = np.asarray(task.get("environment_contacts") or [], dtype=float).reshape(-1, 3)
        table = task.get("table")
        env_w = pos + so3.rotate(quat, env) if len(env) else np.zeros((0, 3))
        if table is not None:
            env_w = env_w[np.abs(env_w[:, 2] - float(table["height"])) <= 1e-3]
        else:
            env_w = np.zeros((0, 3))
        return cls(shape, pos, quat, float(task["mu"]), palm_pos,
                   so3.rotate(palm_quat, np.array([0.0, 0.0, 1.0])), env_w,
                   float(table["mu"]) if table else 1.0,
                   float(table["height"]) if table else None, int(edges),
                   *(path if path is not None else (None, None)))

    @property
    def length(self) -> float:
        """The torque scale: the object's largest radius (as the grasp-quality stage)."""
        return float(self.shape.bounding_radius())

    @property
    def towards_palm(self) -> np.ndarray:
        """(3,) unit: from the object's centre towards the palm's plane, at the start."""
        return self._towards(self.pos[None])[0]

    def _towards(self, pos: np.ndarray) -> np.ndarray:
        z = self.palm_normal / np.linalg.norm(self.palm_normal)
        side = np.where((pos - self.palm_pos) @ z >= 0.0, 1.0, -1.0)
        return -side[:, None] * z

    def frames(self) -> tuple[np.ndarray, np.ndarray]:
        """The object's poses the limits hold at: (K, 3), (K, 4), the start first."""
        if self.path_pos is None:
            return self.pos[None], self.quat[None]
        return (np.vstack([self.pos[None], self.path_pos]),
                np.vstack([self.quat[None], self.path_quat]))

    def along(self, p: np.ndarray, n: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Object-frame points and outward normals (N, 3) carried along the path: world
        points and normals (K, N, 3) and the direction towards the palm (K, 3)."""
        pos, quat = self.frames()
        R = so3.to_matrix(quat)
        pw = pos[:, None] + np.einsum("kab,nb->kna", R, p)
        nw = np.einsum("kab,nb->kna", R, n)
        return pw, nw, self._towards(pos)

    def world(self, points: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Object-frame points and outward normals (N, 3) in the world at the start."""
        return (self.pos + so3.rotate(self.quat, points), so3.rotate(self.quat, normals))

    def _all(self, pw: np.ndarray, nw: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Hand contacts then environment ones: points, inward cone axes and friction."""
        E = len(self.env_points)
        pts = np.vstack([pw, self.env_points])
        axes = np.vstack([-nw, np.tile([0.0, 0.0, 1.0], (E, 1))])
        mu = np.concatenate([np.full(len(pw), self.mu), np.full(E, self.env_mu)])
        return pts, axes, mu

    def pyramid_epsilon(self, pw: np.ndarray, nw: np.ndarray) -> float:
        """The inscribed pyramid's L1 epsilon of world contacts (0 without force closure)."""
        pts, axes, mu = self._all(pw, nw)
        G = wrench_maps(pts, self.pos, self.length)
        return l1_quality(wrenches(G, pyramid_edges(axes, mu, self.edges))).epsilon

    def exact_epsilon(self, pw: np.ndarray, nw: np.ndarray, tol: float = 1e-4) -> float:
        """The exact friction cones' L1 epsilon (the grasp-quality stage's)."""
        pts, axes, mu = self._all(pw, nw)
        G = wrench_maps(pts, self.pos, self.length)
        return exact_epsilon(G, axes, mu, tol, m=self.edges).epsilon

    def score(self, pw: np.ndarray, nw: np.ndarray) -> float:
        """The ascent's objective: the pyramid's epsilon where it closes the grasp, else in
        (-1, 0): how near the best pair of contacts comes to pressing along the line between
        them (1 at an antipodal pair)."""
        eps = self.pyramid_epsilon(pw, nw)
        if eps > 0.0:
            return eps
        return -1.0 + 0.5 * (1.0 + antipodality(pw, -nw)) * 0.999


def antipodality(p: np.ndarray, n_in: np.ndarray) -> float:
    """max over pairs (i, j) of min(n_i . u_ij, n_j . u_ji), u_ij the unit vector from p_i to
    p_j; n the inward normals. 1 for two contacts pressing straight at each other."""
    best = -1.0
    for i in range(len(p)):
        for j in range(i + 1, len(p)):
            u = p[j] - p[i]
            d = float(np.linalg.norm(u))
            if d < 1e-12:
                continue
            u /= d
            best = max(best, min(float(n_in[i] @ u), float(-n_in[j] @ u)))
    return best


@dataclass
class Limits:
    """Where a contact may be."""

    approach_deg: float = 90.0
    tip_radius: float = 0.008
    table_clearance: float = 0.002
    edge_margin: float = 0.004

    def margin(self, shape: Shape) -> float:
        """The edge margin on this shape: at most half its inner radius."""
        inner = float(-shape.signed_distance(np.zeros((1, 3)))[0])
        return min(self.edge_margin, 0.5 * max(inner, 0.0))

    def allowed(self, grasp: Grasp, p: np.ndarray, n: np.ndarray) -> np.ndarray:
        """(N,) bool: each contact (object frame, outward normal) reachable from the palm's
        side, clear of the table and off the surface's edges."""
        pw, nw, u = grasp.along(p, n)
        cos = np.einsum("kna,ka->kn", nw, u)
        ok = (cos >= np.cos(np.radians(self.approach_deg)) - 1e-9).all(axis=0)
        m = self.margin(grasp.shape)
        if m > 0.0:
            back = grasp.shape.project(p - m * n)[0]
            ok &= np.linalg.norm(back - p, axis=1) <= 0.05 * m
        if grasp.table_height is not None:
            r = self.tip_radius
            ok &= (pw[..., 2] + r * nw[..., 2] - r
                   >= grasp.table_height + self.table_clearance - 1e-9).all(axis=0)
        return ok

    def separated(self, p: np.ndarray, others: np.ndarray) -> np.ndarray:
        """(K,) bool: each of the points p (K, 3) more than two tip radii from all others."""
        if len(others) == 0:
            return np.ones(len(p), bool)
        d = np.linalg.norm(p[:, None, :] - others[None, :, :], axis=2)
        return (d > 2.0 * self.tip_radius).all(axis=1)

    def report(self, grasp: Grasp, p: np.ndarray, n: np.ndarray) -> dict[str, float]:
        """The figures the constraints bound, for a set of contacts (object frame): the
        largest approach angle at the start and along the path, the least separation and
        table clearance."""
        pw, nw, u = grasp.along(p, n)
        # rounded below what the limit's own tolerance tells apart (a face normal at exactly
        # 90 degrees reads 90.00000000000001)
        ang = np.round(np.degrees(np.arccos(np.clip(np.einsum("kna,ka->kn", nw, u), -1.0,
                                                    1.0))), 9)
        d = np.linalg.norm(p[:, None] - p[None], axis=2) + np.diag(np.full(len(p), np.inf))
        out = {"approach_angle_start_max_deg": float(ang[0].max()),
               "approach_angle_max_deg": float(ang.max()),
               "separation_min": float(d.min()) if len(p) > 1 else float("inf")}
        if grasp.table_height is not None:
            r = self.tip_radius
            out["table_clearance_min"] = float(
                (pw[..., 2] + r * nw[..., 2] - r - grasp.table_height).min())
        return out


def surface_samples(shape: Shape, n: int) -> tuple[np.ndarray, np.ndarray]:
    """About n points on the surface (object frame) and their outward normals: a Fibonacci
    sphere of directions, each point half the bounding radius out along it projected onto
    the surface (a box's faces, not its edges), near-duplicates removed."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = np.pi * (1.0 + 5.0**0.5) * k
    rho = np.sqrt(1.0 - z * z)
    d = np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=1)
    x, normal, _ = shape.project(0.5 * shape.bounding_radius() * d)
    keep = np.ones(len(x), bool)
    order = np.lexsort(np.round(x / 5e-4).T)
    xs = np.round(x[order] / 5e-4)
    keep[order[1:][np.all(xs[1:] == xs[:-1], axis=1)]] = False
    nrm = normal[keep] / np.linalg.norm(normal[keep], axis=1, keepdims=True)
    return x[keep], nrm


@dataclass
class Choice:
    points: np.ndarray  # (N, 3) object frame
    normals: np.ndarray  # (N, 3) outward, object frame
    epsilon: float  # exact cones
    epsilon_pyramid: float
    evaluations: int
    start_scores: np.ndarray  # (starts,) each start's final pyramid score
    samples: np.ndarray  # (M, 3) object frame
    sample_allowed: np.ndarray  # (M,) bool


class _Search:
    """The state of one multi-start search (counts the evaluations)."""

    def __init__(self, grasp: Grasp, limits: Limits, x: np.ndarray, nrm: np.ndarray):
        self.grasp, self.limits = grasp, limits
        self.x, self.n = x, nrm
        self.evaluations = 0

    def score(self, p: np.ndarray, n: np.ndarray) -> float:
        self.evaluations += 1
        pw, nw = self.grasp.world(p, n)
        return self.grasp.score(pw, nw)

    def start(self, pool: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray | None:
        """A random feasible set of sample indices (None if the samples admit none)."""
        for _ in range(20):
            chosen: list[int] = []
            for i in rng.permutation(pool):
                if self.limits.separated(self.x[i:i + 1], self.x[chosen])[0]:
                    chosen.append(int(i))
                    if len(chosen) == count:
                        return np.asarray(chosen)
        return None

    def ascend(self, idx: np.ndarray, pool: np.ndarray, rounds: int, candidates: int,
               rng: np.random.Generator) -> tuple[np.ndarray, float]:
        """Coordinate ascent over samples from the set idx."""
        best = self.score(self.x[idx], self.n[idx])
        for _ in range(rounds):
            improved = False
            for i in rng.permutation(len(idx)):
                others = np.delete(idx, i)
                near = pool[np.argsort(np.linalg.norm(self.x[pool] - self.x[idx[i]], axis=1),
                                       kind="stable")  # ties in sample order on any CPU
                            [1:1 + candidates // 4]]
                trial = np.unique(np.concatenate([rng.choice(pool, min(candidates, len(pool)),
                                                             replace=False), near]))
                trial = trial[self.limits.separated(self.x[trial], self.x[others])]
                for j in trial:
                    cand = idx.copy()
                    cand[i] = j
                    s = self.score(self.x[cand], self.n[cand])
                    if s > best + 1e-12:
                        best, idx, improved = s, cand, True
            if not improved:
                break
        return idx, best

    def polish(self, p: np.ndarray, n: np.ndarray, best: float, step: float,
               smallest: float = 2e-4) -> tuple[np.ndarray, np.ndarray, float]:
        """Pattern search: each contact moved along the surface by +-step in its two tangent
        directions (re-projected), kept where it is allowed, separated and better; the step
        halves when no move helps."""
        shape = self.grasp.shape
        p, n = p.copy(), n.copy()
        while step >= smallest:
            moved = False
            for i in range(len(p)):
                t = so3.tangent_basis(n[i])
                trial = np.concatenate([p[i] + step * t, p[i] - step * t])
                xs, ns, _ = shape.project(trial)
                ns = ns / np.linalg.norm(ns, axis=1, keepdims=True)
                ok = (self.limits.allowed(self.grasp, xs, ns)
                      & self.limits.separated(xs, np.delete(p, i, axis=0)))
                for k in np.flatnonzero(ok):
                    q, m = p.copy(), n.copy()
                    q[i], m[i] = xs[k], ns[k]
                    s = self.score(q, m)
                    if s > best + 1e-12:
                        best, p, n, moved = s, q, m, True
            if not moved:
                step *= 0.5
        return p, n, best


def choose(grasp: Grasp, limits: Limits, count: int, samples: int, starts: int, rounds: int,
           candidates: int, seed: int, judged: int = 3, exact_tol: float = 1e-4) -> Choice:
    """The best set of ``count`` contacts found (see the module's docstring); raises
    ValueError when the samples admit no feasible set."""
    x, nrm = surface_samples(grasp.shape, samples)
    search = _Search(grasp, limits, x, nrm)
    allowed = limits.allowed(grasp, x, nrm)
    pool = np.flatnonzero(allowed)
    if len(pool) < count:
        raise ValueError(f"only {len(pool)} of {len(x)} surface samples stay reachable from "
                         f"the palm's side (within {limits.approach_deg:g} deg) and clear of "
                         f"the table along the motion; {count} contacts need more "
                         f"(stage.contacts.approach_deg widens the cone)")
    rng = np.random.default_rng(seed)
    # the spacing of the samples: where the pattern search starts
    spacing = float(np.median(np.sort(np.linalg.norm(x[:, None] - x[None], axis=2), axis=1)
                              [:, 1]))
    found: list[tuple[float, np.ndarray, np.ndarray]] = []
    scores = []
    for _ in range(starts):
        idx = search.start(pool, count, rng)
        if idx is None:
            continue
        idx, s = search.ascend(idx, pool, rounds, candidates, rng)
        p, n, s = search.polish(x[idx], nrm[idx], s, spacing)
        scores.append(s)
        found.append((s, p, n))
    if not found:
        raise ValueError(f"no {count} reachable surface samples are more than "
                         f"{2e3 * limits.tip_radius:g} mm (two fingertip radii) apart")
    found.sort(key=lambda f: -f[0])
    best = None
    kept: list[np.ndarray] = []
    for s, p, n in found:
        if any(np.allclose(np.sort(p, axis=0), np.sort(k, axis=0), atol=1e-4) for k in kept):
            continue  # the same set from two starts
        kept.append(p)
        eps = grasp.exact_epsilon(*grasp.world(p, n), tol=exact_tol) if s > 0 else 0.0
        if best is None or (eps, s) > (best[0], best[1]):
            best = (eps, s, p, n)
        if len(kept) == judged:
            break
    _, s, p, n = best
    order = _around(grasp, *grasp.world(p, n))
    p, n = p[order], n[order]
    # judged again in the order kept: the exact epsilon's local solves start from the hull's
    # facets, whose order follows the contacts', so the figure is the one the arrays give
    eps = grasp.exact_epsilon(*grasp.world(p, n), tol=exact_tol) if s > 0 else 0.0
    return Choice(p, n, float(eps), float(max(s, 0.0)), search.evaluations,
                  np.asarray(scores), x, allowed)


def _around(grasp: Grasp, pw: np.ndarray, nw: np.ndarray) -> np.ndarray:
    """The contacts in order of their angle about the palm's axis through the object."""
    u = grasp.towards_palm
    t = so3.tangent_basis(u)
    r = pw - grasp.pos
    return np.argsort(np.arctan2(r @ t[1], r @ t[0]), kind="stable")
