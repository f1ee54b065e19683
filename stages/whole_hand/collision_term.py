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

    def far(self, p: np.ndarray, r: float, eps: float) -> np.ndarray:
        """Whether a sphere of radius r about each point p (..., 3) is beyond eps of it."""
        return col.sphere_beyond(p, r, eps, self.plane, self.centre, self.radius)


class Collision:
    name = "collision"

    def __init__(self, object_geom: Any, object_radius: float) -> None:
        self.object_geom = object_geom
        self.object_radius = float(object_radius)
        self._static: tuple | None = None

    @staticmethod
    def _link_blocks(s: WholeHandState, finger: int, items: list) -> np.ndarray:
        """coef . d w / d q_finger (B, dof) for witnesses w on the finger's links: items of
        (link, frame, witness, coef); joint m moves a point on link l >= m by
        w_m x (w - o_m), so the row is w_m . ((w - o_m) x coef)."""
        f = s.model.hand.fingers[finger]
        st = s.chains[finger]
        link = np.minimum(np.array([it[0] for it in items]), f.joints - 1)
        t = np.array([it[1] for it in items])
        W = np.array([it[2] for it in items])
        coef = np.array([it[3] for it in items])
        lever = W[:, None, :] - st.o[t]  # (B, k, 3)
        dtheta = np.einsum("bka,bka->bk", st.w[t], so3.cross(lever, coef[:, None, :]))
        dtheta *= np.arange(f.joints)[None, :] <= link[:, None]
        return dtheta @ coupling_matrix(f)

    def _pairs(self, m: Any, bodies: list) -> tuple[list, np.ndarray, np.ndarray]:
        """What does not change over the solve, built on the first evaluation: the
        (body, obstacle) pairs (a link that starts on the palm is not checked against it) and
        the pairs of bodies on different fingers."""
        if self._static is None:
            fin = np.array([b.finger for b in bodies])
            ia, ib = np.triu_indices(len(bodies), 1)
            keep = fin[ia] != fin[ib]
            obs = [(a, ob) for ob in m.obstacles for a in range(len(bodies))
                   if not (ob.name == "palm"
                           and col.starts_on_palm(m.hand.fingers[bodies[a].finger],
                                                  bodies[a].link))]
            self._static = (obs, ia[keep], ib[keep])
        return self._static

    def evaluate(self, s: WholeHandState, jac: bool) -> Residual:
        m = s.model
        fs = s.floating
        Rb, bp = m.base_R, m.base_p
        slices = m.hand.q_slices()
        eye = col.transform(np.eye(3), np.zeros(3))
        # every body at every frame: R (T, B, 3, 3), P (T, B, 3)
        bodies = col.chain_bodies(m.hand.fingers, s.chains, slice(None))
        obs_pairs, ia, ib = self._pairs(m, bodies)
        nb = len(bodies)
        R = np.stack([b.R for b in bodies], axis=1)
        P = np.stack([b.p for b in bodies], axis=1)
        rad = np.array([b.radius for b in bodies])
        # broad phase for every frame and pair at once: bounding spheres, planes
        near_pair = (np.linalg.norm(P[:, ia] - P[:, ib], axis=2)
                     <= rad[ia] + rad[ib] + m.eps)  # (T, pairs)
        p_obj = (fs.p - bp) @ Rb  # (T, 3), palm frame
        near_obj = (np.linalg.norm(P - p_obj[:, None], axis=2)
                    <= rad + self.object_radius + m.eps)  # (T, B)
        near_fix = np.zeros((m.T, len(obs_pairs)), dtype=bool)
        for k, (a, ob) in enumerate(obs_pairs):
            near_fix[:, k] = ~ob.far(P[:, a], rad[a], m.eps)
        per_frame = len(ia) + nb + len(obs_pairs)
        # near pairs: (row, coal result, body A, body B or None, frame if B is the object
        # else -1, frame)
        near: list[tuple] = []
        TA: dict[tuple[int, int], Any] = {}

        def tr(t: int, a: int) -> Any:
            if (t, a) not in TA:
                TA[(t, a)] = col.transform(R[t, a], P[t, a])
            return TA[(t, a)]

        for t, k in zip(*np.nonzero(near_pair)):
            A, B = bodies[ia[k]], bodies[ib[k]]
            near.append((t * per_frame + k, col.query(A.geom, tr(t, ia[k]), B.geom,
                                                      tr(t, ib[k])), A, B, -1, t))
        T_obj: dict[int, Any] = {}
        for t, a in zip(*np.nonzero(near_obj)):
            if t not in T_obj:
                T_obj[t] = col.transform(Rb.T @ fs.Rm[t], p_obj[t])
            near.append((t * per_frame + len(ia) + a,
                         col.query(bodies[a].geom, tr(t, a), self.object_geom, T_obj[t]),
                         bodies[a], None, t, t))
        for t, k in zip(*np.nonzero(near_fix)):
            a, ob = obs_pairs[k]
            near.append((t * per_frame + len(ia) + nb + k,
                         col.query(bodies[a].geom, tr(t, a), ob.geom, eye), bodies[a], None,
                         -1, t))
        row0 = m.T * per_frame
        res = np.zeros(row0)
        tb = TripletBuilder()
        if not near:
            return tb.residual(res)
        pen = np.array([it[1].penetration for it in near])
        r, d = sqrt_g(pen, m.eps)
        rows = np.array([it[0] for it in near])
        res[rows] = r
        if jac:
            per_finger: dict[int, list] = {}
            obj_rows, obj_t, obj_p, obj_d = [], [], [], []
            for (row, c, A, B, t_obj, t), dk in zip(near, d):
                if dk == 0.0:
                    continue
                per_finger.setdefault(A.finger, []).append((A.link, t, c.point1,
                                                            dk * c.normal, row))
                if B is not None:  # the other body's witness moves the other way
                    per_finger.setdefault(B.finger, []).append((B.link, t, c.point2,
                                                                -dk * c.normal, row))
                elif t_obj >= 0:  # the object's witness moves with the object's pose
                    n_w = Rb @ (dk * c.normal)
                    lever = Rb @ c.point2 + bp - fs.p[t]
                    obj_rows.append(row)
                    obj_t.append(t)
                    obj_p.append(-n_w)
                    obj_d.append(n_w @ so3.skew(lever) @ fs.Jl[t])
            for i, items in per_finger.items():
                blocks = self._link_blocks(s, i, items)
                tb.add(np.array([it[4] for it in items]),
                       m.Q(np.array([it[1] for it in items]), slices[i].start),
                       blocks[:, None, :])
            if obj_rows:
                L = m.floating.layout
                ts = np.array(obj_t)
                tb.add(np.array(obj_rows), L.P(ts), np.array(obj_p)[:, None, :])
                tb.add(np.array(obj_rows), L.D(ts), np.array(obj_d)[:, None, :])
        return tb.residual(res)
