"""Finger wrapping (003's "finger wrapping"; GraspIt!'s auto-grasp): from a starting posture
every finger closes until each of its links touches the object or its joints reach their
limits.

Each coordinate turns at its ``closing`` rate (rad per unit step; 0 holds it). A step that
would push a body (a link's capsule or a fingertip's sphere) more than ``tolerance`` into
the object is cut back by bisection to the first touch. A body that touches stops every
coordinate that moves it (the joints before it on its finger: turning them further would
push it in), and the joints after it close on, so that the finger wraps link by link. A
coupled coordinate (the human DIP-PIP coupling, the DLR Hand II's medial and distal joints)
moves every joint it drives, and stops when any of them is stopped. A coordinate at its limit
stops there. Distances are coal's (:mod:`stages.lib.hands.collision`).

A link lying along a flat face touches it along a line, and a distance query's witness point
is then any point of that line; such a link's contacts are the ends of its segment that touch
(each end's sphere of the link's radius against the object), which are defined, and the
witness point only where neither end touches (a link on a curved surface).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from stages.lib.hands.collision import Contact, hand_bodies, query, sphere, transform
from stages.lib.hands.morphology import Hand

#: a body this close to the object (m) touches it
TOUCH = 2e-4
#: how far a body may go into the object before a step is cut back (m)
TOLERANCE = 1e-4


@dataclass
class Touch:
    finger: int
    link: int  # the tip is link = joints
    body: str
    contact: Contact  # body 1 the hand's, body 2 the object (palm frame)


@dataclass
class Wrap:
    q: np.ndarray  # (nq,) the closed posture
    path: np.ndarray  # (steps + 1, nq) the postures on the way
    #: per coordinate: "contact", "limit", "held" (closing rate 0) or "open" (out of steps)
    stop: list[str] = field(default_factory=list)
    touches: list[Touch] = field(default_factory=list)

    @property
    def penetration_max(self) -> float:
        return max((t.contact.penetration for t in self.touches), default=-np.inf)


def _coordinates_moving(hand: Hand, finger: int, link: int) -> list[int]:
    """The hand coordinates that move a body of this finger: those driving its joints
    0..link (every joint for the tip)."""
    f = hand.fingers[finger]
    s = hand.q_slices()[finger]
    last = min(link, f.joints - 1)
    return sorted({s.start + int(c) for c in f.source[:last + 1]})


def body_contacts(hand: Hand, q: np.ndarray, geom: Any, R: np.ndarray, p: np.ndarray
                  ) -> list[tuple[Any, Contact]]:
    """Every body of the hand at ``q`` against the object (palm frame)."""
    T = transform(R, p)
    return [(b, query(b.geom, transform(b.R, b.p), geom, T)) for b in hand_bodies(hand, q)]


def wrap(hand: Hand, q_start: np.ndarray, closing: np.ndarray, geom: Any, R: np.ndarray,
         p: np.ndarray, step: float = np.radians(1.0), max_steps: int = 600,
         touch: float = TOUCH, tolerance: float = TOLERANCE) -> Wrap:
    """Close the hand from ``q_start`` on the object ``geom`` at pose (R, p) in the palm
    frame; raises ValueError if the start already goes into the object."""
    q = np.clip(np.asarray(q_start, dtype=float), hand.q_min, hand.q_max)
    rate = np.asarray(closing, dtype=float).reshape(hand.nq)
    stop = ["held" if r == 0 else "" for r in rate]

    def depth(x: np.ndarray) -> tuple[float, list[tuple[Any, Contact]]]:
        hits = body_contacts(hand, x, geom, R, p)
        return max(c.penetration for _, c in hits), hits

    deepest, hits = depth(q)
    if deepest > tolerance:
        worst = max(hits, key=lambda h: h[1].penetration)
        raise ValueError(f"the starting posture has {worst[0].name} "
                         f"{deepest * 1e3:.2f} mm inside the object")

    def halt(hits: list[tuple[Any, Contact]]) -> None:
        for b, c in hits:
            if c.penetration > -touch:
                for k in _coordinates_moving(hand, b.finger, b.link):
                    if not stop[k]:
                        stop[k] = "contact"

    halt(hits)
    path = [q.copy()]
    for _ in range(max_steps):
        moving = np.array([not s for s in stop])
        if not moving.any():
            break
        target = np.clip(q + step * rate * moving, hand.q_min, hand.q_max)
        deepest, hits = depth(target)
        if deepest > tolerance:
            lo, hi = 0.0, 1.0
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                if depth(q + mid * (target - q))[0] > tolerance:
                    hi = mid
                else:
                    lo = mid
                if (hi - lo) * step * np.abs(rate).max() < 1e-7:
                    break
            target = q + lo * (target - q)
            hits = depth(target)[1]
        q = target
        path.append(q.copy())
        halt(hits)
        for k in np.flatnonzero(moving):
            if not stop[k] and (q[k] <= hand.q_min[k] and rate[k] < 0
                                or q[k] >= hand.q_max[k] and rate[k] > 0):
                stop[k] = "limit"
    stop = [s or "open" for s in stop]
    return Wrap(q, np.asarray(path), stop, surface_contacts(hand, q, geom, R, p, touch))


def surface_contacts(hand: Hand, q: np.ndarray, geom: Any, R: np.ndarray, p: np.ndarray,
                     touch: float = TOUCH) -> list[Touch]:
    """The hand's contacts with the object at ``q``: each touching tip's, and each touching
    link's segment ends (its witness point where no end touches)."""
    T = transform(R, p)
    out = []
    for b, c in body_contacts(hand, q, geom, R, p):
        if c.penetration <= -touch:
            continue
        if b.link >= hand.fingers[b.finger].joints:  # a fingertip's sphere
            out.append(Touch(b.finger, b.link, b.name, c))
            continue
        f = hand.fingers[b.finger]
        axis, half = b.R[:, 2], 0.5 * float(f.lengths[b.link])
        ends = [query(sphere(f.link_radius), transform(np.eye(3), b.p + s * half * axis),
                      geom, T) for s in (-1.0, 1.0)]
        ends = [e for e in ends if e.penetration > -touch]
        out += [Touch(b.finger, b.link, b.name, e) for e in ends] or [
            Touch(b.finger, b.link, b.name, c)]
    return out
