"""Distances and penetrations through coal, with one sign convention: ``penetration`` is
positive when two bodies overlap (the depth), negative when apart (minus the distance), as
the smooth penalty g(x) of 000 takes it.

Bodies are convex: capsule links, sphere tips, boxes, half-spaces (ground, table) and the
convex hull of a mesh or of a non-primitive analytic shape (coal's penetration depth between
non-convex BVH meshes is not meaningful, so meshes enter as hulls).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Sequence

import numpy as np

from stages.lib.geometry import so3
from stages.lib.hands import capsules

_X_FROM_Z = so3.to_matrix(so3.from_axis_angle(np.array([0.0, 1.0, 0.0]), np.pi / 2))


@dataclass
class Contact:
    penetration: float  # > 0: overlapping by this depth; < 0: apart by -penetration
    point1: np.ndarray  # witness on body 1 (world)
    point2: np.ndarray  # witness on body 2 (world)
    normal: np.ndarray  # unit, from body 1 towards body 2


def transform(R: np.ndarray, p: np.ndarray) -> Any:
    import coal

    T = coal.Transform3s()
    T.setRotation(np.asarray(R, dtype=float))
    T.setTranslation(np.asarray(p, dtype=float))
    return T


def capsule_x(radius: float, length: float) -> tuple[Any, np.ndarray, np.ndarray]:
    """A capsule from (0,0,0) to (length,0,0) of a link frame: (geometry, R, p) in that frame."""
    import coal

    return coal.Capsule(radius, length), _X_FROM_Z, np.array([0.5 * length, 0.0, 0.0])


def sphere(radius: float) -> Any:
    import coal

    return coal.Sphere(radius)


def box(half_extents: Sequence[float]) -> Any:
    import coal

    return coal.Box(*(2.0 * np.asarray(half_extents, dtype=float)))


def halfspace(normal: Sequence[float], offset: float) -> Any:
    """The solid {x : n . x <= offset} (a table top at height h: n = +z, offset = h)."""
    import coal

    n = np.asarray(normal, dtype=float)
    return coal.Halfspace(n / np.linalg.norm(n), float(offset))


def convex_hull(points: np.ndarray) -> Any:
    import coal

    vec = coal.StdVec_Vec3s()
    for v in np.asarray(points, dtype=float):
        vec.append(v)
    return coal.Convex.convexHull(vec, False, None)  # Qhull, through coal


def object_geometry(shape: Any) -> Any:
    """coal geometry of an object shape in its object frame."""
    import coal

    kind = getattr(shape, "kind", "")
    if kind == "sphere":
        return coal.Sphere(shape.radius)
    if kind == "box":
        return box(shape.half_extents)
    if kind == "capsule":
        return coal.Capsule(shape.radius, 2 * shape.half_height)
    if kind == "cylinder":
        return coal.Cylinder(shape.radius, 2 * shape.half_height)
    if kind == "ellipsoid":
        return coal.Ellipsoid(*shape.semi_axes)
    from stages.lib.geometry.mesh import surface_mesh

    verts, _ = surface_mesh(shape, 24)  # meshes and the egg: their convex hull
    return convex_hull(verts)


@lru_cache(maxsize=1)
def _signed_distance_request() -> Any:
    """One request for every query (its settings never change; building it per query cost
    more than many of the queries)."""
    import coal

    req = coal.DistanceRequest()
    req.enable_signed_distance = True
    return req


def query(g1: Any, T1: Any, g2: Any, T2: Any) -> Contact:
    import coal

    res = coal.DistanceResult()
    d = coal.distance(g1, T1, g2, T2, _signed_distance_request(), res)
    # np.array copies coal's vectors; the norm by hand: a synthesis or whole-hand solve
    # makes 10^5 queries, and coal's own distance is a sixth of each
    n = np.array(res.normal, dtype=float)
    nn = math.sqrt(float(n @ n))
    return Contact(-float(d), np.array(res.getNearestPoint1(), dtype=float),
                   np.array(res.getNearestPoint2(), dtype=float), n / nn if nn > 0 else n)


def _capsule(geom: Any) -> tuple[float, float] | None:
    """(half length, radius) of a coal capsule or sphere (a capsule of zero length)."""
    kind = type(geom).__name__
    if kind == "Sphere":
        return 0.0, float(geom.radius)
    if kind == "Capsule":
        return float(geom.halfLength), float(geom.radius)
    return None


def contacts(g1: Any, R1: np.ndarray, P1: np.ndarray, g2: Any, R2: np.ndarray,
             P2: np.ndarray) -> capsules.Contacts:
    """``query`` at M pose pairs, R (M, 3, 3) and P (M, 3), as arrays; g1 and g2 are one
    geometry each or one per pair. In closed form (stages.lib.hands.capsules) where g1 is a
    capsule or sphere and g2 a capsule, sphere, half-space or box (coal where a capsule's
    axis enters the box), from coal otherwise; every kind batched over its pairs."""
    M = len(P1)
    g1s = list(g1) if isinstance(g1, (list, tuple)) else [g1] * M
    g2s = list(g2) if isinstance(g2, (list, tuple)) else [g2] * M
    out = capsules.Contacts(np.zeros(M), np.zeros((M, 3)), np.zeros((M, 3)),
                            np.zeros((M, 3)))
    if not M:
        return out
    geoms = {id(g): g for g in g1s + g2s}
    i1 = np.array([id(g) for g in g1s])
    i2 = np.array([id(g) for g in g2s])

    def capsule_table(ids: np.ndarray) -> np.ndarray:
        """(half length, radius) of each pair's geometry, NaN where it is no capsule."""
        u, inv = np.unique(ids, return_inverse=True)
        table = np.array([_capsule(geoms[int(i)]) or (np.nan, np.nan) for i in u])
        return table[inv.ravel()]

    hr1, hr2 = capsule_table(i1), capsule_table(i2)
    on1 = ~np.isnan(hr1[:, 0])
    a1 = R1[:, :, 2]  # coal's capsule lies along its z
    todo = np.ones(M, dtype=bool)

    def put(rows: np.ndarray, hit: capsules.Contacts) -> None:
        for name in ("penetration", "point1", "point2", "normal"):
            getattr(out, name)[rows] = getattr(hit, name)
        todo[rows] = False

    both = np.flatnonzero(on1 & ~np.isnan(hr2[:, 0]))
    if len(both):
        put(both, capsules.capsule_capsule(P1[both], a1[both], hr1[both, 0], hr1[both, 1],
                                           P2[both], R2[both][:, :, 2], hr2[both, 0],
                                           hr2[both, 1]))
    for key in np.unique(i2[on1 & todo]):
        g = geoms[int(key)]
        rows = np.flatnonzero(on1 & todo & (i2 == key))
        kind = type(g).__name__
        if kind == "Halfspace":
            n = R2[rows] @ np.array(g.n, dtype=float)
            put(rows, capsules.capsule_halfspace(
                P1[rows], a1[rows], hr1[rows, 0], hr1[rows, 1], n,
                float(g.d) + np.einsum("ma,ma->m", n, P2[rows])))
        elif kind == "Box":
            hit = capsules.capsule_box(P1[rows], a1[rows], hr1[rows, 0], hr1[rows, 1],
                                       P2[rows], R2[rows], np.array(g.halfSide, dtype=float))
            put(rows, hit)
            # where the axis enters the box, coal's depth (the least separating
            # translation), which the closed form underestimates
            todo[rows[hit.penetration >= hr1[rows, 1]]] = True
    rest = np.flatnonzero(todo)
    if len(rest):
        put(rest, _coal([g1s[i] for i in rest], R1[rest], P1[rest], [g2s[i] for i in rest],
                        R2[rest], P2[rest]))
    return out


def _coal(g1s: list, R1: np.ndarray, P1: np.ndarray, g2s: list, R2: np.ndarray,
          P2: np.ndarray) -> capsules.Contacts:
    hits = [query(g1s[m], transform(R1[m], P1[m]), g2s[m], transform(R2[m], P2[m]))
            for m in range(len(P1))]
    if not hits:
        z = np.zeros((0, 3))
        return capsules.Contacts(np.zeros(0), z, z, z)
    return capsules.Contacts(np.array([h.penetration for h in hits]),
                             np.array([h.point1 for h in hits]),
                             np.array([h.point2 for h in hits]),
                             np.array([h.normal for h in hits]))


@dataclass
class BodyPose:
    name: str
    finger: int
    link: int  # link index; the tip is link = joints
    geom: Any
    R: np.ndarray
    p: np.ndarray


def hand_bodies(hand: Any, q: np.ndarray) -> list[BodyPose]:
    """Capsule links and sphere tips of a hand at one configuration (palm frame)."""
    from stages.lib.hands.kinematics import finger_fk

    out = []
    for j, (f, s) in enumerate(zip(hand.fingers, hand.q_slices())):
        st = finger_fk(f, np.asarray(q, dtype=float)[None, s])
        for i in range(f.joints):
            if f.lengths[i] <= 0:
                continue
            g, R0, p0 = capsule_x(f.link_radius, float(f.lengths[i]))
            R = st.R[0, i]
            out.append(BodyPose(f"{f.name}_link{i}", j, i, g, R @ R0, st.o[0, i] + R @ p0))
        out.append(BodyPose(f"{f.name}_tip", j, f.joints, sphere(f.tip_radius), np.eye(3),
                            st.tip[0]))
    return out


def collision_pairs(bodies: Sequence[BodyPose]) -> list[tuple[int, int]]:
    """Every pair of bodies except neighbours on the same finger (they share a joint)."""
    pairs = []
    for a in range(len(bodies)):
        for b in range(a + 1, len(bodies)):
            A, B = bodies[a], bodies[b]
            if A.finger == B.finger and abs(A.link - B.link) <= 1:
                continue
            pairs.append((a, b))
    return pairs


def self_penetrations(hand: Any, q: np.ndarray) -> list[tuple[str, str, Contact]]:
    bodies = hand_bodies(hand, q)
    return [(bodies[a].name, bodies[b].name,
             query(bodies[a].geom, transform(bodies[a].R, bodies[a].p),
                   bodies[b].geom, transform(bodies[b].R, bodies[b].p)))
            for a, b in collision_pairs(bodies)]


def penetrations_with(hand: Any, q: np.ndarray, geom: Any, R: np.ndarray, p: np.ndarray
                      ) -> list[tuple[str, Contact]]:
    """Each hand body against one other body (an object, the table), palm frame."""
    T = transform(R, p)
    return [(b.name, query(b.geom, transform(b.R, b.p), geom, T))
            for b in hand_bodies(hand, q)]


def starts_on_palm(finger: Any, link: int) -> bool:
    """Whether link ``link`` of a finger starts at the finger's base, on the palm (every link
    before it has zero length); such links are not checked against the palm."""
    return link < finger.joints and float(np.sum(finger.lengths[:link])) <= 1e-9


def sphere_beyond(p: np.ndarray, r: float, eps: float,
                  plane: tuple[np.ndarray, float] | None = None,
                  centre: np.ndarray | None = None, radius: float | None = None) -> np.ndarray:
    """Broad phase: whether a sphere of radius r about each point p (..., 3) is more than eps
    from a body bounded by the half-space n . x <= d (``plane``) or by a sphere of ``radius``
    about ``centre`` (one per point, or one for all); never, for an unbounded body."""
    if plane is not None:
        n, d = plane
        return p @ n - d > r + eps  # well on the free side
    if radius is not None:
        return np.linalg.norm(p - centre, axis=-1) > radius + r + eps
    return np.zeros(p.shape[:-1], dtype=bool)


@dataclass
class ChainBody:
    """A finger body at one configuration, with a bounding sphere for the broad phase."""

    finger: int
    link: int  # the tip is link = joints
    geom: Any
    R: np.ndarray  # (3, 3), or (K, 3, 3) over K configurations
    p: np.ndarray  # (3,), or (K, 3)
    radius: float  # a sphere of this radius about p holds the body


def chain_bodies(fingers: Sequence[Any], chains: Sequence[Any], k: Any) -> list[ChainBody]:
    """Capsule links (zero-length ones left out) and sphere tips of every finger at the
    configuration k of their batched chain states; k may also be a slice or index array,
    giving every body's R (K, 3, 3) and p (K, 3) over those configurations at once."""
    out = []
    for i, (f, st) in enumerate(zip(fingers, chains)):
        for j in range(f.joints):
            L = float(f.lengths[j])
            if L <= 1e-6:
                continue
            g, R0, p0 = capsule_x(f.link_radius, L)
            R = st.R[k, j]
            out.append(ChainBody(i, j, g, R @ R0, st.o[k, j] + R @ p0, 0.5 * L + f.link_radius))
        tip = st.tip[k]
        out.append(ChainBody(i, f.joints, sphere(f.tip_radius),
                             np.broadcast_to(np.eye(3), tip.shape[:-1] + (3, 3)), tip,
                             f.tip_radius))
    return out
