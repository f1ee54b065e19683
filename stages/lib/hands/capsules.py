"""Closed-form penetrations of capsules (a sphere is a capsule of zero length) with each other
and with half-spaces, vectorised over any number of pairs, in ``collision.query``'s
convention: penetration > 0 when overlapping, the normal unit from body 1 towards body 2,
witnesses on the two surfaces along the normal.

A collision term asks for 10^5 pairs per solve; coal answers each through Python for tens of
microseconds, which is most of a solve's time for the finger links. The closest points of two
segments follow Ericson (Real-Time Collision Detection, 5.1.9): the unconstrained minimiser
of |P1 + s d1 - P2 - t d2|, clamped to [0, 1] with the other parameter re-solved."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_EPS = 1e-14


@dataclass
class Contacts:
    """Many pairs at once: penetration (M,), witnesses point1/point2 (M, 3), normal (M, 3)."""

    penetration: np.ndarray
    point1: np.ndarray
    point2: np.ndarray
    normal: np.ndarray


def segment_closest(p1: np.ndarray, d1: np.ndarray, p2: np.ndarray, d2: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Parameters (s, t) in [0, 1] of the closest points p1 + s d1 and p2 + t d2 of two
    segments (..., 3); either segment may be a point (d = 0)."""
    r = p1 - p2
    a = np.einsum("...i,...i->...", d1, d1)
    e = np.einsum("...i,...i->...", d2, d2)
    f = np.einsum("...i,...i->...", d2, r)
    c = np.einsum("...i,...i->...", d1, r)
    b = np.einsum("...i,...i->...", d1, d2)
    pt1, pt2 = a <= _EPS, e <= _EPS
    denom = a * e - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        # both segments proper: the lines' closest point, 0 where they are parallel
        s = np.where(denom > _EPS * np.maximum(a * e, _EPS),
                     np.clip((b * f - c * e) / denom, 0.0, 1.0), 0.0)
        t = (b * s + f) / np.where(pt2, 1.0, e)
        s = np.where(t < 0.0, np.clip(-c / np.where(pt1, 1.0, a), 0.0, 1.0), s)
        s = np.where(t > 1.0, np.clip((b - c) / np.where(pt1, 1.0, a), 0.0, 1.0), s)
        t = np.clip(t, 0.0, 1.0)
        # segment 2 a point: s from segment 1 alone; segment 1 a point: t from segment 2
        s = np.where(pt2, np.clip(-c / np.where(pt1, 1.0, a), 0.0, 1.0), s)
        t = np.where(pt2, 0.0, np.where(pt1, np.clip(f / np.where(pt2, 1.0, e), 0.0, 1.0), t))
        s = np.where(pt1, 0.0, s)
    return s, t


def _perpendicular(v: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to each v (..., 3): the normal of segments that cross."""
    other = np.where(np.abs(v[..., :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    p = np.cross(v, other)
    n = np.linalg.norm(p, axis=-1, keepdims=True)
    return np.where(n > _EPS, p / np.maximum(n, _EPS), [0.0, 0.0, 1.0])


def capsule_capsule(c1: np.ndarray, a1: np.ndarray, h1: np.ndarray, r1: np.ndarray,
                    c2: np.ndarray, a2: np.ndarray, h2: np.ndarray, r2: np.ndarray
                    ) -> Contacts:
    """Capsules of centre c (M, 3), unit axis a (M, 3), half length h (M,) and radius r (M,)."""
    p1, d1 = c1 - h1[:, None] * a1, 2.0 * h1[:, None] * a1
    p2, d2 = c2 - h2[:, None] * a2, 2.0 * h2[:, None] * a2
    s, t = segment_closest(p1, d1, p2, d2)
    q1 = p1 + s[:, None] * d1
    q2 = p2 + t[:, None] * d2
    diff = q2 - q1
    dist = np.linalg.norm(diff, axis=1)
    # axes that cross (or coincide) have no closest direction: any perpendicular will do
    axis = np.where((np.einsum("ij,ij->i", d1, d1) > _EPS)[:, None], d1, d2)
    n = np.where(dist[:, None] > 1e-12, diff / np.maximum(dist, 1e-12)[:, None],
                 _perpendicular(axis))
    return Contacts(r1 + r2 - dist, q1 + r1[:, None] * n, q2 - r2[:, None] * n, n)


def capsule_halfspace(c: np.ndarray, a: np.ndarray, h: np.ndarray, r: np.ndarray,
                      normal: np.ndarray, offset: np.ndarray | float) -> Contacts:
    """Capsules (as ``capsule_capsule``) against the solids {x : n . x <= offset}, one
    normal (3,) or one per pair (M, 3)."""
    n = np.asarray(normal, dtype=float)
    n = np.broadcast_to(n / np.linalg.norm(n, axis=-1, keepdims=True), c.shape)
    side = np.einsum("ma,ma->m", a, n)
    # the end nearest the solid (either end when the axis lies along the plane)
    end = c - np.where(side >= 0.0, 1.0, -1.0)[:, None] * h[:, None] * a
    height = np.einsum("ma,ma->m", end, n) - offset
    return Contacts(r - height, end - r[:, None] * n, end - height[:, None] * n, -n.copy())


def box_signed_distance(p: np.ndarray, half: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Signed distance of points p (..., 3) from a box of half extents ``half`` about the
    origin (negative inside), its gradient (the outward unit normal) and the nearest point
    of the box's surface."""
    q = np.abs(p) - half
    sign = np.where(p >= 0.0, 1.0, -1.0)
    out = np.maximum(q, 0.0)
    d_out = np.linalg.norm(out, axis=-1)
    inside = d_out <= 0.0
    face = np.argmax(q, axis=-1)
    e = np.eye(3)[face] * sign
    grad = np.where(inside[..., None], e, out * sign / np.maximum(d_out, 1e-300)[..., None])
    sd = np.where(inside, np.max(q, axis=-1), d_out)
    near = np.where(inside[..., None], np.where(np.eye(3)[face] > 0, sign * half, p),
                    np.clip(p, -half, half))
    return sd, grad, near


def _box_sd(p: np.ndarray, half: np.ndarray) -> np.ndarray:
    """The signed distance alone (the search's inner loop)."""
    q = np.abs(p) - half
    return np.sqrt(np.einsum("...i,...i->...", np.maximum(q, 0.0), np.maximum(q, 0.0))) + \
        np.minimum(q.max(axis=-1), 0.0)


#: golden-section steps along a capsule's axis: the bracket shrinks to 0.618^40 (4e-9) of the axis
_GOLDEN_STEPS = 40


def capsule_box(c: np.ndarray, a: np.ndarray, h: np.ndarray, r: np.ndarray,
                box_c: np.ndarray, box_R: np.ndarray, half: np.ndarray) -> Contacts:
    """Capsules (as ``capsule_capsule``) against boxes of centre box_c (M, 3), orientation
    box_R (M, 3, 3) and half extents ``half`` (3,). The box's signed distance is convex, so
    along the capsule's axis it has one minimum, found by golden-section search over every
    pair at once. Exact while the axis stays outside the box (penetration below the
    capsule's radius); once the axis enters, this is the depth of its deepest point, which
    is less than the least translation that separates the two (coal's penetration)."""
    p0 = np.einsum("mab,ma->mb", box_R, c - h[:, None] * a - box_c)  # the box's frame
    d = np.einsum("mab,ma->mb", box_R, 2.0 * h[:, None] * a)
    lo, hi = np.zeros(len(c)), np.ones(len(c))
    g = 0.5 * (np.sqrt(5.0) - 1.0)
    x1, x2 = hi - g * (hi - lo), lo + g * (hi - lo)
    f1 = _box_sd(p0 + x1[:, None] * d, half)
    f2 = _box_sd(p0 + x2[:, None] * d, half)
    for _ in range(_GOLDEN_STEPS):
        left = f1 <= f2  # the minimum is in [lo, x2]
        hi = np.where(left, x2, hi)
        lo = np.where(left, lo, x1)
        x2n = np.where(left, x1, lo + g * (hi - lo))
        x1n = np.where(left, hi - g * (hi - lo), x2)
        new = np.where(left, x1n, x2n)
        fn = _box_sd(p0 + new[:, None] * d, half)
        f1, f2 = np.where(left, fn, f2), np.where(left, f1, fn)
        x1, x2 = x1n, x2n
    s = 0.5 * (lo + hi)
    ends = np.stack([np.zeros_like(s), s, np.ones_like(s)], axis=1)  # an end may be lower
    pts = p0[:, None] + ends[..., None] * d[:, None]
    sd_all = _box_sd(pts, half)
    best = np.argmin(sd_all, axis=1)
    p = pts[np.arange(len(c)), best]
    sd, grad, near = box_signed_distance(p, half)
    n_w = -np.einsum("mab,mb->ma", box_R, grad)  # from the capsule into the box
    axis_pt = np.einsum("mab,mb->ma", box_R, p) + box_c
    return Contacts(r - sd, axis_pt + r[:, None] * n_w,
                    np.einsum("mab,mb->ma", box_R, near) + box_c, n_w)
