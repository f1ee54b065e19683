"""The collision term of 000's synthesis: sum over body pairs of g(penetration), as residuals
sqrt(g(pen)). Bodies: the fingers' capsule links and tip spheres, the object at each keyframe,
the palm (the half-space below its plane; a finger's first link starts on it and is left
out) and the table. Penetrations come from coal with witness points and the normal n from
body 1 to body 2; with the witnesses held in their bodies (the envelope theorem),
d pen = n . (d w_1 - d w_2)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from stages.geometry.penalty import sqrt_g
from stages.hands import collision as col
from stages.hands.kinematics import finger_fk, link_point_jacobians
from stages.optim.cost import Residual, TripletBuilder


@dataclass
class Obstacle:
    """A static body in the palm frame at every keyframe (object), or always (palm, table)."""

    name: str
    geom: Any
    R: np.ndarray  # (K, 3, 3)
    p: np.ndarray  # (K, 3)


@dataclass
class _Body:
    finger: int
    link: int  # joints for the tip
    geom: Any
    R: np.ndarray
    p: np.ndarray


def _bodies(s: Any, k: int) -> list[_Body]:
    m = s.model
    out = []
    for i, v in enumerate(s.vars):
        fin = m.finger(i, v)
        st = finger_fk(fin, v["q"][k:k + 1])
        for j in range(fin.joints):
            L = float(fin.lengths[j])
            if L <= 1e-6:
                continue
            g, R0, p0 = col.capsule_x(fin.link_radius, L)
            R = st.R[0, j]
            out.append(_Body(i, j, g, R @ R0, st.o[0, j] + R @ p0))
        out.append(_Body(i, fin.joints, col.sphere(fin.tip_radius), np.eye(3), st.tip[0]))
    return out


class Collision:
    name = "collision"

    def __init__(self, obstacles: list[Obstacle]) -> None:
        self.obstacles = obstacles

    def _point_jac(self, s: Any, body: _Body, k: int, w: np.ndarray) -> dict[str, np.ndarray]:
        m = s.model
        v = s.vars[body.finger]
        fin = m.finger(body.finger, v)
        link = min(body.link, fin.joints - 1)
        if body.link >= fin.joints:
            along = np.ones(1)
        else:
            st = finger_fk(fin, v["q"][k:k + 1])
            d = st.R[0, link, :, 0]
            L = max(float(fin.lengths[link]), 1e-12)
            along = np.clip([(w - st.o[0, link]) @ d / L], 0.0, 1.0)
        return link_point_jacobians(fin, v["q"][k:k + 1], v["a"], link, w[None], along)

    def _add(self, tb: TripletBuilder, s: Any, row: int, body: _Body, k: int, w: np.ndarray,
             coef: np.ndarray) -> None:
        """coef (3,) = dr/dw for the witness w on ``body`` at keyframe k."""
        o = s.offs[body.finger]
        kj = s.model.fingers[body.finger].joints
        D = self._point_jac(s, body, k, w)
        r = np.array([row])
        tb.add(r, np.array([o["b"]]), (coef @ D["b"][0])[None, None])
        tb.add(r, np.array([o["a"]]), (coef @ D["a"][0].reshape(3, 3 * kj))[None, None])
        tb.add(r, np.array([o["l"]]), (coef @ D["l"][0])[None, None])
        tb.add(r, np.array([o["q"] + kj * k]), (coef @ D["q"][0])[None, None])

    def evaluate(self, s: Any, jac: bool) -> Residual:
        m = s.model
        res, tb, row = [], TripletBuilder(), 0
        for k in range(m.K):
            bodies = _bodies(s, k)
            pairs = []
            for a in range(len(bodies)):
                A = bodies[a]
                for b in range(a + 1, len(bodies)):  # other fingers only
                    if bodies[b].finger != A.finger:
                        pairs.append((A, bodies[b]))
                for ob in self.obstacles:
                    if ob.name == "palm" and A.link == 0:
                        continue  # the first link starts on the palm
                    pairs.append((A, ob))
            for A, B in pairs:
                if isinstance(B, Obstacle):
                    c = col.query(A.geom, col.transform(A.R, A.p), B.geom,
                                  col.transform(B.R[k], B.p[k]))
                else:
                    c = col.query(A.geom, col.transform(A.R, A.p), B.geom,
                                  col.transform(B.R, B.p))
                r, d = sqrt_g(np.array([c.penetration]), m.eps)
                res.append(r[0])
                if jac and d[0] != 0.0:
                    self._add(tb, s, row, A, k, c.point1, d[0] * c.normal)
                    if not isinstance(B, Obstacle):
                        self._add(tb, s, row, B, k, c.point2, -d[0] * c.normal)
                row += 1
        return tb.residual(np.asarray(res, dtype=float))
