"""Printable parts of a hand: one solid per link and the palm, built with Manifold's exact
booleans (every result a closed two-manifold), in millimetres, each in its own link frame.

A link is the capsule of the hand model (``link_radius`` about its x axis, from its joint to
the next) with, at each of its joints, half of a lap joint: near a joint (within ``reach``
of its axis) each of the two parts keeps only its own side of a plane through the joint
normal to the axis, ``clearance`` apart, and carries a boss there, a disc about the axis of
the link's radius. The region and the planes turn into themselves about the axis, so the
two halves never meet, whatever the joint's angle. The two bosses of a joint face each other across the gap and turn on a
common shaft: the parent's boss holds the shaft (a bore of the shaft's diameter), the
child's holds the bearing (a seat of its outer diameter) that turns on it. A lap joint
works for any axis direction: a joint whose axis runs along the links (a twist) becomes a
coaxial pair, one across them a hinge. The child takes the side its link leaves the joint
on (for an axis across the link, either side: the positive one).

The palm is the model's plate (``palm_radius``, 4 mm below the palm plane) with each
finger's first joint, the plate's half of it, on a post down to the plate. The last link
carries the fingertip: a sphere of ``tip_radius`` at its end.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from stages.lib.hands.export import PALM_THICKNESS
from stages.lib.hands.morphology import Finger, Hand

MM = 1000.0  # parts are drawn in millimetres
#: a boss's radius over its link's: a hair inside the link's surface, so that no two
#: surfaces of a part are tangent (a boolean of tangent surfaces leaves vertices where two
#: sheets touch at a point)
BOSS = 0.95


@dataclass(frozen=True)
class Build:
    """What the workshop fits (m): the shaft, the bearing turning on it, the gap between the
    two halves of a joint, and the circle resolution of the solids."""

    shaft_diameter: float = 0.003
    bearing_outer_diameter: float = 0.006
    bearing_width: float = 0.0025
    clearance: float = 0.0003
    segments: int = 48

    @classmethod
    def from_config(cls, c: dict[str, Any]) -> "Build":
        b = c["bearing"]
        return cls(float(c["shaft_diameter"]), float(b["outer_diameter"]), float(b["width"]),
                   float(c["clearance"]), int(c["segments"]))


@dataclass
class Part:
    """One printed solid: its name, the URDF link whose frame it is drawn in, the solid."""

    name: str
    link: str
    solid: Any  # manifold3d.Manifold, millimetres, in the link's frame


def _frame(axis: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """The 3x4 transform (mm) taking z to the unit ``axis`` and 0 to ``origin`` (m)."""
    z = np.asarray(axis, float) / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    R = np.column_stack([x, np.cross(z, x), z])
    return np.column_stack([R, np.asarray(origin, float) * MM])


def child_side(axis: np.ndarray) -> float:
    """+1 or -1: the side of the joint's plane (along ``axis``, in the child's frame) the child
    link leaves on; an axis across the link (|a_x| < 0.1) gives +1."""
    return -1.0 if axis[0] < -0.1 else 1.0


def reach(f: Finger, q: np.ndarray | None = None) -> np.ndarray:
    """(k,) how far from joint i's axis its lap reaches (m), for the finger's coordinates
    over a plan q (T, dof; None: straight). Within the lap each link keeps its own side of
    the joint's plane, so there the two cannot meet however far the joint folds; beyond it
    they are whole. Two links of radius r leaving a joint at an angle phi apart stay clear
    beyond 1.1 r / sin(phi / 2) (their axes 2 s sin(phi / 2) apart at s from the joint),
    so the lap reaches that far at the plan's sharpest fold, at least 1.5 r, at most half
    of the shorter link (a link's two laps meet at most at its middle). At the palm, 1.5 r
    (or half the first link)."""
    from stages.lib.hands.kinematics import finger_fk

    r = f.link_radius
    fold = np.full(f.joints, np.pi)  # the smallest angle between the links at each joint
    if q is not None and f.joints > 1:
        st = finger_fk(f, np.atleast_2d(np.asarray(q, float)))
        x = st.R[:, :, :, 0]  # (T, k, 3) each link's direction
        cos = -np.einsum("tij,tij->ti", x[:, :-1], x[:, 1:])  # parent back, child forward
        fold[1:] = np.arccos(np.clip(cos, -1.0, 1.0)).min(axis=0)
    out = np.empty(f.joints)
    for i in range(f.joints):
        half = 0.5 * f.lengths[i] if f.lengths[i] > 0 else r
        if i == 0:
            out[i] = min(1.5 * r, half)
        else:
            need = 1.1 * r / max(np.sin(0.5 * fold[i]), 1e-3)
            out[i] = min(max(need, 1.5 * r), 0.5 * f.lengths[i - 1], half)
    return np.maximum(out, 0.5 * r)


class Solids:
    """The primitive solids, in millimetres."""

    def __init__(self, build: Build) -> None:
        import manifold3d as m3d

        self.m3d, self.n = m3d, int(build.segments)
        self.build = build

    def capsule(self, length: float, radius: float) -> Any:
        M = self.m3d.Manifold
        a = M.sphere(radius * MM, self.n)
        if length <= 0:
            return a
        return M.batch_hull([a, a.translate((length * MM, 0.0, 0.0))])

    def sphere(self, center: np.ndarray, radius: float) -> Any:
        return self.m3d.Manifold.sphere(radius * MM, self.n).translate(tuple(center * MM))

    def disc(self, axis: np.ndarray, origin: np.ndarray, radius: float, z0: float,
             z1: float) -> Any:
        """A cylinder about ``axis`` through ``origin`` from z0 to z1 along it (m)."""
        c = self.m3d.Manifold.cylinder((z1 - z0) * MM, radius * MM, -1.0, self.n)
        return c.translate((0.0, 0.0, z0 * MM)).transform(_frame(axis, origin))

    def half_space(self, axis: np.ndarray, origin: np.ndarray, offset: float,
                   size: float) -> Any:
        """The side z >= offset of the plane normal to ``axis`` through ``origin``, within a
        cube of ``size`` (m) about it."""
        s = size * MM
        box = self.m3d.Manifold.cube((s, s, s), True).translate((0.0, 0.0, offset * MM + s / 2))
        return box.transform(_frame(axis, origin))


def lap(S: Solids, axis: np.ndarray, center: np.ndarray, side: float, reach_: float,
        radius: float) -> Any:
    """What a part gives up at a joint (mm): within ``reach_`` of the joint's axis (and
    ``reach_ + radius`` along it either way), all but its own side (``side`` along ``axis``) of the joint's plane, a
    gap short of it. The cylinder and the half-spaces turn into themselves about the axis,
    so what the two parts keep there never meets, at any angle."""
    a = np.asarray(axis, float) * side
    zone = S.disc(a, center, reach_, -(reach_ + radius), reach_ + radius)
    return zone - S.half_space(a, center, 0.5 * S.build.clearance, 4.0 * (reach_ + radius))


def _joint_half(S: Solids, body: Any, axis: np.ndarray, center: np.ndarray, side: float,
                reach_: float, radius: float, bore: float) -> Any:
    """``body`` (mm) as one part of a lap joint: its lap given up, a boss on its side (a
    disc about the axis, BOSS times ``radius``) and the joint's bore (``bore`` across)."""
    gap = 0.5 * S.build.clearance
    a = np.asarray(axis, float) * side
    boss = S.disc(a, center, BOSS * radius, gap, radius)
    out = body - lap(S, axis, center, side, reach_, radius) + boss
    # the bore runs through both bosses and the gap: the shaft's length (2 radii and the gap)
    return out - S.disc(a, center, 0.5 * bore, -radius, radius)


def link_part(S: Solids, f: Finger, i: int, rho: np.ndarray) -> Part:
    """Link i of finger f, in its own frame (joint i at the origin, the link along x), with
    the laps' reaches rho (k,) of :func:`reach`."""
    r, L = f.link_radius, float(f.lengths[i])
    body = S.capsule(L, r)
    last = i == f.joints - 1
    if last:
        body = body + S.sphere(np.array([L, 0.0, 0.0]), f.tip_radius)
    # joint i: this link is the child and holds the bearing
    body = _joint_half(S, body, f.axes[i], np.zeros(3), child_side(f.axes[i]), rho[i], r,
                       S.build.bearing_outer_diameter)
    if not last:
        # joint i + 1: this link is the parent and holds the shaft
        a = f.axes[i + 1]
        body = _joint_half(S, body, a, np.array([L, 0.0, 0.0]), -child_side(a), rho[i + 1],
                           r, S.build.shaft_diameter)
    return Part(f"{f.name}_link{i}", f"{f.name}_link{i}", body)


def _clear_of_lap(start: np.ndarray, ends: np.ndarray, c: np.ndarray, a: np.ndarray,
                  rho: float, length: float, margin: float) -> np.ndarray:
    """(K,) whether each strut from ``start`` to ``ends`` (K, 3), ``margin`` thick, keeps out
    of a lap (:func:`lap`: within rho of the axis a through c, ``length`` along it either
    way, on the side -a of the plane through c)."""
    s = np.linspace(0.0, 1.0, 33)[:, None, None]
    d = start + s * (ends[None] - start) - c  # (33, K, 3)
    along = d @ a
    radial = np.linalg.norm(d - along[..., None] * a, axis=2)
    out = (along >= margin) | (radial >= rho + margin) | (np.abs(along) >= length + margin)
    return out.all(axis=0)


def _plate_points(radius: float, z: float) -> np.ndarray:
    """Points (K, 3) spread over a disc of ``radius`` at height z: rings 2 mm apart."""
    pts = [np.zeros(2)]
    for rr in np.arange(0.002, radius + 1e-9, 0.002):
        n = max(int(2.0 * np.pi * rr / 0.002), 6)
        ang = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
        pts.append(rr * np.column_stack([np.cos(ang), np.sin(ang)]))
    xy = np.vstack(pts)
    return np.column_stack([xy, np.full(len(xy), z)])


def palm_part(S: Solids, hand: Hand) -> Part:
    """The palm plate with the plate's half of every finger's first joint (palm frame)."""
    from stages.lib.geometry import so3

    t = PALM_THICKNESS
    plate = S.disc(np.array([0.0, 0.0, 1.0]), np.zeros(3), hand.palm_radius, -t, 0.0)
    laps, posts, bores = [], [], []
    for f in hand.fingers:
        R = so3.to_matrix(f.base_quat)
        a = R @ f.axes[0] * -child_side(f.axes[0])  # the plate's side of joint 0
        c = f.base_pos
        r = f.link_radius
        rho = float(reach(f)[0])  # the first joint's lap does not depend on the plan
        gap = 0.5 * S.build.clearance
        boss = S.disc(a, c, BOSS * r, gap, r)
        # a post from the boss to the plate that keeps out of the finger's lap (within rho
        # of the axis, on the finger's side): from the boss along the axis to a knee beyond
        # the lap on the plate's side, then straight to the nearest foot on the plate
        # (inside its rim) whose strut passes the lap at a link radius or more
        knee = c + (rho + 2.0 * r) * a
        feet = _plate_points(max(hand.palm_radius - r, 0.0), -0.5 * t)
        clear = _clear_of_lap(knee, feet, c, a, rho, rho + r, r + gap)
        # the nearest clear foot; failing one, the nearest, the strut notched where it
        # would enter the lap
        pick = int(np.argmin(np.linalg.norm(feet - knee, axis=1) + np.where(clear, 0.0, 1.0)))
        xy = feet[pick, :2]
        # the strut two thirds of a link thick: it carries the finger's reaction, as a link
        # does, over a shorter span
        foot = S.disc(np.array([0.0, 0.0, 1.0]), np.array([xy[0], xy[1], -t]), 2 * r / 3, 0.0,
                      t)
        bend = S.sphere(knee, 2 * r / 3)
        keep = S.half_space(a, c, gap, 4.0 * (rho + 2.0 * r))
        laps.append(lap(S, a, c, 1.0, rho, r))
        posts.append((S.m3d.Manifold.batch_hull([boss, bend]) ^ keep)
                     + S.m3d.Manifold.batch_hull([bend, foot]))
        bores.append(S.disc(a, c, 0.5 * S.build.shaft_diameter, -r, r))
    # no post in any finger's lap
    given = S.m3d.Manifold.batch_boolean(laps, S.m3d.OpType.Add)
    plate = plate + S.m3d.Manifold.batch_boolean(posts, S.m3d.OpType.Add) - given
    return Part("palm", "palm", plate - S.m3d.Manifold.batch_boolean(bores, S.m3d.OpType.Add))


def reaches(hand: Hand, q: np.ndarray | None = None) -> list[np.ndarray]:
    """:func:`reach` of every finger over the hand's plan q (T, nq; None: straight)."""
    return [reach(f, None if q is None else np.atleast_2d(q)[:, s])
            for f, s in zip(hand.fingers, hand.q_slices())]


#: the least wall (m) a boss keeps around its bearing's seat
WALL_MIN = 0.001


def fits(hand: Hand, build: Build) -> str | None:
    """Why the hardware does not fit the hand's links (None: it fits): the bearing's seat
    inside a boss of the link's radius with WALL_MIN of wall, its width within the boss,
    the shaft inside the bearing."""
    if build.shaft_diameter >= build.bearing_outer_diameter:
        return (f"the shaft ({build.shaft_diameter * 1e3:g} mm) does not fit inside the "
                f"bearing ({build.bearing_outer_diameter * 1e3:g} mm outside)")
    for f in hand.fingers:
        r = f.link_radius
        least = (0.5 * build.bearing_outer_diameter + WALL_MIN) / BOSS
        if least > r:
            return (f"finger {f.name}: a bearing of {build.bearing_outer_diameter * 1e3:g} mm "
                    f"needs links of at least {least * 1e3:.1f} mm radius (they have "
                    f"{r * 1e3:g} mm)")
        if build.bearing_width > r - 0.5 * build.clearance:
            return (f"finger {f.name}: a bearing {build.bearing_width * 1e3:g} mm wide does not "
                    f"fit a boss {(r - 0.5 * build.clearance) * 1e3:g} mm deep")
    return None


def hand_parts(hand: Hand, build: Build, q: np.ndarray | None = None) -> list[Part]:
    """The palm, then every finger's links in order, their laps reaching as far as the plan
    q (T, nq) folds its joints. ValueError where the hardware does not fit (:func:`fits`)."""
    why = fits(hand, build)
    if why:
        raise ValueError(why)
    S = Solids(build)
    rho = reaches(hand, q)
    return [palm_part(S, hand)] + [link_part(S, f, i, rho[n]) for n, f in enumerate(hand.fingers)
                                   for i in range(f.joints)]


def joint_centres(hand: Hand, q: np.ndarray, rho: list[np.ndarray]
                  ) -> list[tuple[np.ndarray, float]]:
    """Each joint's centre (palm frame, m) at coordinates q (nq,), and its lap's reach."""
    from stages.lib.hands.kinematics import finger_fk

    out = []
    for f, s, r in zip(hand.fingers, hand.q_slices(), rho):
        st = finger_fk(f, np.asarray(q, float)[s][None])
        out += [(st.o[0, i], float(r[i])) for i in range(f.joints)]
    return out


def link_poses(hand: Hand, q: np.ndarray) -> dict[str, np.ndarray]:
    """Each part's link frame in the palm frame at coordinates q: a 4x4 (m) per link name."""
    from stages.lib.hands.kinematics import finger_fk

    out = {"palm": np.eye(4)}
    for f, s in zip(hand.fingers, hand.q_slices()):
        st = finger_fk(f, np.asarray(q, float)[s][None])
        for i in range(f.joints):
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = st.R[0, i], st.o[0, i]
            out[f"{f.name}_link{i}"] = T
    return out


def mesh(solid: Any) -> tuple[np.ndarray, np.ndarray]:
    """A solid's vertices (N, 3, mm) and outward-wound triangles (M, 3)."""
    m = solid.to_mesh()
    return (np.asarray(m.vert_properties, float)[:, :3],
            np.asarray(m.tri_verts, np.int64))


def placed(solid: Any, pose: np.ndarray) -> Any:
    """The solid carried by the 4x4 pose (m) into the palm frame (mm)."""
    T = np.column_stack([pose[:3, :3], pose[:3, 3] * MM])
    return solid.transform(T)
