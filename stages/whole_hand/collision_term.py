"""The collision term of 000's whole-hand optimisation: sum over body pairs of
g(penetration) at every frame, as residuals sqrt(g(pen)). Bodies: the fingers' capsule links
and tip spheres, the object (its pose is a variable), the palm half-space (a finger's first
link starts on it and is left out) and the table or any other fixed obstacle.

Penetrations come from coal with witness points and the normal n from body 1 to body 2; with
the witnesses held in their bodies (the envelope theorem), d pen = n . (d w_1 - d w_2). A
witness on finger link l moves with the joints up to l, d w = sum_m w_m x (w - o_m) dtheta_m;
one on the object moves with the object, d w = dp + dtheta x (w - p), dtheta = J_l(delta)
d delta (world frame)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from stages.geometry import so3
from stages.geometry.penalty import sqrt_g
from stages.hands import collision as col
from stages.optim.cost import Residual, TripletBuilder
from stages.whole_hand.problem import WholeHandState, coupling_matrix


@dataclass
class FixedBody:
    """A body fixed in the palm frame: the palm, the table, an external object."""

    name: str
    geom: Any
    plane: tuple[np.ndarray, float] | None = None  # half-space n . x <= d (broad phase)
    centre: np.ndarray | None = None  # else a sphere about centre holds it
    radius: float | None = None

    def far(self, p: np.ndarray, r: float, eps: float) -> bool:
        if self.plane is not None:
            n, d = self.plane
            return float(n @ p - d) > r + eps
        if self.radius is not None:
            return float(np.linalg.norm(p - self.centre)) > self.radius + r + eps
        return False


def _bodies(s: WholeHandState, t: int) -> list[tuple[int, int, Any, np.ndarray, np.ndarray,
                                                     float]]:
    """(finger, link, geometry, R, p, bounding radius) of every hand body at frame t."""
    out = []
    for i, (f, st) in enumerate(zip(s.model.hand.fingers, s.chains)):
        for j in range(f.joints):
            L = float(f.lengths[j])
            if L <= 1e-6:
                continue
            g, R0, p0 = col.capsule_x(f.link_radius, L)
            R = st.R[t, j]
            out.append((i, j, g, R @ R0, st.o[t, j] + R @ p0, 0.5 * L + f.link_radius))
        out.append((i, f.joints, col.sphere(f.tip_radius), np.eye(3), st.tip[t],
                    f.tip_radius))
    return out


class Collision:
    name = "collision"

    def __init__(self, object_geom: Any, object_radius: float) -> None:
        self.object_geom = object_geom
        self.object_radius = float(object_radius)

    def _link_rows(self, s: WholeHandState, finger: int, link: int, t: int,
                   point: np.ndarray, coef: np.ndarray) -> np.ndarray:
        """coef . d point / d q_finger (dof,) for a point on ``link`` of ``finger``."""
        f = s.model.hand.fingers[finger]
        st = s.chains[finger]
        last = min(link, f.joints - 1)
        lever = point[None, :] - st.o[t, :last + 1]
        dtheta = np.cross(st.w[t, :last + 1], lever) @ coef  # (last+1,)
        return dtheta @ coupling_matrix(f)[:last + 1]

    def evaluate(self, s: WholeHandState, jac: bool) -> Residual:
        m = s.model
        fs = s.floating
        Rb, bp = m.base_R, m.base_p
        slices = m.hand.q_slices()
        fixed: list[FixedBody] = m.obstacles
        res: list[float] = []
        tb = TripletBuilder()
        hand_items: dict[int, list] = {}  # finger -> [(row, t, block)]
        obj_items: list = []  # (row, t, d pen/d p (3,), d pen/d delta (3,))
        row = 0
        for t in range(m.T):
            bodies = _bodies(s, t)
            R_obj = Rb.T @ fs.Rm[t]
            p_obj = Rb.T @ (fs.p[t] - bp)
            T_obj = col.transform(R_obj, p_obj)
            for a, (fa, la, ga, Ra, pa, ra) in enumerate(bodies):
                Ta = col.transform(Ra, pa)
                others = [(b, bodies[b]) for b in range(a + 1, len(bodies))
                          if bodies[b][0] != fa]
                for _, (fb, lb, gb, Rbd, pb, rb) in others:
                    if np.linalg.norm(pa - pb) > ra + rb + m.eps:
                        res.append(0.0)
                    else:
                        c = col.query(ga, Ta, gb, col.transform(Rbd, pb))
                        r, d = sqrt_g(np.array([c.penetration]), m.eps)
                        res.append(float(r[0]))
                        if jac and d[0] != 0.0:
                            hand_items.setdefault(fa, []).append(
                                (row, t, self._link_rows(s, fa, la, t, c.point1,
                                                         d[0] * c.normal)))
                            hand_items.setdefault(fb, []).append(
                                (row, t, self._link_rows(s, fb, lb, t, c.point2,
                                                         -d[0] * c.normal)))
                    row += 1
                # the object
                if np.linalg.norm(pa - p_obj) > ra + self.object_radius + m.eps:
                    res.append(0.0)
                else:
                    c = col.query(ga, Ta, self.object_geom, T_obj)
                    r, d = sqrt_g(np.array([c.penetration]), m.eps)
                    res.append(float(r[0]))
                    if jac and d[0] != 0.0:
                        k = d[0] * c.normal
                        hand_items.setdefault(fa, []).append(
                            (row, t, self._link_rows(s, fa, la, t, c.point1, k)))
                        n_w = Rb @ k
                        lever = Rb @ c.point2 + bp - fs.p[t]
                        obj_items.append((row, t, -n_w, n_w @ so3.skew(lever) @ fs.Jl[t]))
                row += 1
                for ob in fixed:
                    if ob.name == "palm" and col.starts_on_palm(m.hand.fingers[fa], la):
                        continue  # links that start at the base start on the palm
                    if ob.far(pa, ra, m.eps):
                        res.append(0.0)
                    else:
                        c = col.query(ga, Ta, ob.geom, col.transform(np.eye(3), np.zeros(3)))
                        r, d = sqrt_g(np.array([c.penetration]), m.eps)
                        res.append(float(r[0]))
                        if jac and d[0] != 0.0:
                            hand_items.setdefault(fa, []).append(
                                (row, t, self._link_rows(s, fa, la, t, c.point1,
                                                         d[0] * c.normal)))
                    row += 1
        if jac:
            for i, items in hand_items.items():
                rows = np.array([it[0] for it in items])
                ts = np.array([it[1] for it in items])
                blocks = np.array([it[2] for it in items])[:, None, :]
                tb.add(rows, m.Q(ts, slices[i].start), blocks)
            if obj_items:
                L = m.floating.layout
                rows = np.array([it[0] for it in obj_items])
                ts = np.array([it[1] for it in obj_items])
                tb.add(rows, L.P(ts), np.array([it[2] for it in obj_items])[:, None, :])
                tb.add(rows, L.D(ts), np.array([it[3] for it in obj_items])[:, None, :])
        return tb.residual(np.asarray(res, dtype=float))
