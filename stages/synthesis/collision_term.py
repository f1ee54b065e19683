"""The collision term of 000's synthesis: sum over body pairs of g(penetration), as residuals
sqrt(g(pen)). Bodies: the fingers' capsule links and tip spheres, the object at each keyframe,
the palm (the half-space below its plane; links that start at a finger's base start on it
and are left out) and the table. Penetrations come from coal with witness points and the
normal n from body 1 to body 2; with the witnesses held in their bodies (the envelope
theorem), d pen = n . (d w_1 - d w_2)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from stages.geometry.penalty import sqrt_g
from stages.hands import collision as col
from stages.hands.kinematics import ChainState, link_point_jacobians
from stages.optim.cost import Residual, TripletBuilder


@dataclass
class Obstacle:
    """A static body in the palm frame at every keyframe (object), or always (palm, table)."""

    name: str
    geom: Any
    R: np.ndarray  # (K, 3, 3)
    p: np.ndarray  # (K, 3)
    #: broad phase: a sphere of this radius about p holds the body (None: unbounded)
    radius: float | None = None
    #: broad phase for a half-space n . x <= d
    plane: tuple[np.ndarray, float] | None = None

    def far(self, k: int, centre: np.ndarray, radius: float, eps: float) -> bool:
        if self.radius is not None:
            return float(np.linalg.norm(centre - self.p[k])) > self.radius + radius + eps
        if self.plane is not None:
            n, d = self.plane
            return float(n @ centre - d) > radius + eps  # well on the free side
        return False


class Collision:
    name = "collision"

    def __init__(self, obstacles: list[Obstacle]) -> None:
        self.obstacles = obstacles

    @staticmethod
    def _flush(tb: TripletBuilder, s: Any, pending: list) -> None:
        """Jacobian rows of all witnesses, batched per (finger, link): d r = coef . d w."""
        groups: dict[tuple[int, int], list] = {}
        for item in pending:
            groups.setdefault((item[0], item[1]), []).append(item)
        for (i, link_body), items in groups.items():
            fin, full, v = s.finger_models[i], s.chain[i], s.vars[i]
            kj = fin.joints
            ks = np.array([it[2] for it in items])
            W = np.array([it[3] for it in items])
            coef = np.array([it[4] for it in items])
            rows = np.array([it[5] for it in items])
            link = min(link_body, kj - 1)
            st = ChainState(full.R[ks], full.o[ks], full.w[ks], full.tip[ks], full.R_tip[ks])
            if link_body >= kj:
                along = np.ones(len(ks))
            else:
                d = st.R[:, link, :, 0]
                L = max(float(fin.lengths[link]), 1e-12)
                along = np.clip(np.einsum("bi,bi->b", W - st.o[:, link], d) / L, 0.0, 1.0)
            D = link_point_jacobians(fin, v["q"][ks], v["a"], link, W, along, state=st)
            o = s.offs[i]
            B = len(ks)
            tb.add(rows, np.full(B, o["b"]), np.einsum("bi,bij->bj", coef, D["b"])[:, None])
            tb.add(rows, np.full(B, o["a"]),
                   np.einsum("bi,bij->bj", coef, D["a"].reshape(B, 3, 3 * kj))[:, None])
            tb.add(rows, np.full(B, o["l"]), np.einsum("bi,bij->bj", coef, D["l"])[:, None])
            tb.add(rows, o["q"] + kj * ks, np.einsum("bi,bij->bj", coef, D["q"])[:, None])

    def evaluate(self, s: Any, jac: bool) -> Residual:
        m = s.model
        res, tb, row = [], TripletBuilder(), 0
        pending: list = []  # (finger, link, keyframe, witness, coef, row)
        for k in range(m.K):
            bodies = col.chain_bodies(s.finger_models, s.chain, k)
            pairs = []
            for a in range(len(bodies)):
                A = bodies[a]
                for b in range(a + 1, len(bodies)):  # other fingers only
                    if bodies[b].finger != A.finger:
                        pairs.append((A, bodies[b]))
                for ob in self.obstacles:
                    if ob.name == "palm" and col.starts_on_palm(s.finger_models[A.finger],
                                                                A.link):
                        continue  # links that start at the base start on the palm
                    pairs.append((A, ob))
            for A, B in pairs:
                if (B.far(k, A.p, A.radius, m.eps) if isinstance(B, Obstacle)
                        else np.linalg.norm(A.p - B.p) > A.radius + B.radius + m.eps):
                    res.append(0.0)  # far apart: g = 0 with zero slope
                    row += 1
                    continue
                if isinstance(B, Obstacle):
                    c = col.query(A.geom, col.transform(A.R, A.p), B.geom,
                                  col.transform(B.R[k], B.p[k]))
                else:
                    c = col.query(A.geom, col.transform(A.R, A.p), B.geom,
                                  col.transform(B.R, B.p))
                r, d = sqrt_g(np.array([c.penetration]), m.eps)
                res.append(r[0])
                if jac and d[0] != 0.0:
                    pending.append((A.finger, A.link, k, c.point1, d[0] * c.normal, row))
                    if not isinstance(B, Obstacle):
                        pending.append((B.finger, B.link, k, c.point2, -d[0] * c.normal, row))
                row += 1
        if jac and pending:
            self._flush(tb, s, pending)
        return tb.residual(np.asarray(res, dtype=float))
