"""The collision term of 000's synthesis: sum over body pairs of g(penetration), as residuals
sqrt(g(pen)). Bodies: the fingers' capsule links and tip spheres, the object at each keyframe,
the palm (the half-space below its plane; links that start at a finger's base start on it
and are left out) and the table. Penetrations come from collision.contacts (closed forms for
capsules against capsules, half-spaces and boxes; coal otherwise) with witness points and
the normal n from body 1 to body 2; with the witnesses held in their bodies (the envelope
theorem), d pen = n . (d w_1 - d w_2)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from stages.lib.geometry.penalty import sqrt_g
from stages.lib.hands import collision as col
from stages.lib.hands.kinematics import ChainState, link_point_jacobians
from stages.lib.optimisation.cost import Residual, TripletBuilder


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

    def far(self, centre: np.ndarray, radius: float, eps: float) -> np.ndarray:
        """Whether a sphere of ``radius`` about the centre at each keyframe (K, 3) is beyond
        eps of the body (K,)."""
        return col.sphere_beyond(centre, radius, eps, self.plane, self.p, self.radius)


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
        # every body over all keyframes: R (K, 3, 3), p (K, 3)
        bodies = col.chain_bodies(s.finger_models, s.chain, slice(None))
        pairs: list[tuple[int, Any]] = []  # (body, later body on another finger | obstacle)
        for a, A in enumerate(bodies):
            pairs += [(a, b) for b in range(a + 1, len(bodies))
                      if bodies[b].finger != A.finger]
            # links that start at the base start on the palm
            pairs += [(a, ob) for ob in self.obstacles
                      if not (ob.name == "palm"
                              and col.starts_on_palm(s.finger_models[A.finger], A.link))]
        # broad phase at every keyframe at once; a pair far apart has g = 0 with zero slope
        near = np.empty((m.K, len(pairs)), dtype=bool)
        for j, (a, B) in enumerate(pairs):
            A = bodies[a]
            if isinstance(B, Obstacle):
                near[:, j] = ~B.far(A.p, A.radius, m.eps)
            else:
                near[:, j] = ~(np.linalg.norm(A.p - bodies[B].p, axis=-1)
                               > A.radius + bodies[B].radius + m.eps)
        res = np.zeros(near.size)
        tb = TripletBuilder()
        ks, js = np.nonzero(near)  # keyframe by keyframe, the pairs in order
        if not len(ks):
            return tb.residual(res)
        # every near pair at every keyframe in one batch of closed forms (coal for the rest);
        # the bodies, then the obstacles, stacked over keyframes
        items = bodies + list(self.obstacles)
        R_all = np.stack([it.R for it in items], axis=1)  # (K, bodies + obstacles, 3, 3)
        P_all = np.stack([it.p for it in items], axis=1)
        slot = {id(ob): len(bodies) + i for i, ob in enumerate(self.obstacles)}
        ia = np.array([a for a, _ in pairs])
        ib = np.array([slot[id(B)] if isinstance(B, Obstacle) else B for _, B in pairs])
        a_k, b_k = ia[js], ib[js]
        hit = col.contacts([items[a].geom for a in a_k], R_all[ks, a_k], P_all[ks, a_k],
                           [items[b].geom for b in b_k], R_all[ks, b_k], P_all[ks, b_k])
        pen, w1, w2, nrm = hit.penetration, hit.point1, hit.point2, hit.normal
        r, d = sqrt_g(pen, m.eps)
        rows = ks * len(pairs) + js
        res[rows] = r
        if jac:
            pending: list = []  # (finger, link, keyframe, witness, coef, row)
            for i in np.flatnonzero(d != 0.0):
                a, B = pairs[js[i]]
                pending.append((bodies[a].finger, bodies[a].link, ks[i], w1[i],
                                d[i] * nrm[i], rows[i]))
                if not isinstance(B, Obstacle):
                    pending.append((bodies[B].finger, bodies[B].link, ks[i], w2[i],
                                    -d[i] * nrm[i], rows[i]))
            if pending:
                self._flush(tb, s, pending)
        return tb.residual(res)
