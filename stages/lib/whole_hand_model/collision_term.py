"""The collision term of 000's whole-hand optimisation: sum over body pairs of
g(penetration) at every frame, as residuals sqrt(g(pen)). Bodies: the fingers' capsule links
and tip spheres, the object (its pose is a variable), the palm half-space (a finger's first
link starts on it and is left out) and the table or any other fixed obstacle.

The bodies are checked at every frame and at ``substeps`` points between consecutive frames,
so that no link sweeps through the object from one frame to the next unseen. Between frames
t and t+1, at s in (0, 1), the hand is at q = (1 - s) q_t + s q_{t+1} and the object at
p = (1 - s) p_t + s p_{t+1}, orientation exp((1 - s) delta_t + s delta_{t+1}) slerp(q_ref,t,
q_ref,t+1, s): the interpolation of the problem's own variables, so a sample's derivatives
are those of a frame, split (1 - s) and s between the two frames.

Penetrations between finger bodies (capsules and spheres) and of finger bodies with
half-spaces (palm, table) and with a sphere, capsule or box object are closed forms
(stages.lib.hands.capsules), vectorised over every sample and pair; against any other body, and
where a link's axis enters a box, they come from coal. Each has witness points and
the normal n from body 1 to body 2; with
the witnesses held in their bodies (the envelope theorem), d pen = n . (d w_1 - d w_2). A
witness on finger link l moves with the joints up to l, d w = sum_m w_m x (w - o_m) dtheta_m;
one on the object moves with the object, d w = dp + dtheta x (w - p), dtheta = J_l(delta)
d delta (world frame)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from stages.lib.geometry import so3
from stages.lib.geometry.penalty import sqrt_g
from stages.lib.hands import collision as col
from stages.lib.optimisation.cost import Residual, TripletBuilder
from stages.lib.hands.kinematics import finger_fk
from stages.lib.whole_hand_model.problem import WholeHandState, coupling_matrix


@dataclass
class Samples:
    """Where the collision term looks: sample k is at (1 - s_k) frame a_k + s_k frame b_k."""

    a: np.ndarray
    b: np.ndarray
    s: np.ndarray

    @classmethod
    def between(cls, T: int, substeps: int) -> "Samples":
        """Every frame, then ``substeps`` evenly spaced points inside every step."""
        s_in = np.arange(1, substeps + 1) / (substeps + 1)
        a = np.concatenate([np.arange(T), np.repeat(np.arange(T - 1), substeps)])
        s = np.concatenate([np.zeros(T), np.tile(s_in, max(T - 1, 0))])
        b = np.minimum(np.where(s > 0, a + 1, a), T - 1)
        return cls(a, b, s)

    def __len__(self) -> int:
        return len(self.s)

    def mix(self, x: np.ndarray) -> np.ndarray:
        """(1 - s) x_a + s x_b for per-frame values x (T, ...)."""
        w = self.s.reshape((-1,) + (1,) * (x.ndim - 1))
        return (1 - w) * x[self.a] + w * x[self.b]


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

    def __init__(self, object_geom: Any, object_radius: float, substeps: int = 0) -> None:
        self.object_geom = object_geom
        self.object_radius = float(object_radius)
        self.substeps = int(substeps)
        self._static: tuple | None = None
        self._box: tuple | None = None

    @staticmethod
    def _link_blocks(s: WholeHandState, chains: list, finger: int, link: np.ndarray,
                     t: np.ndarray, W: np.ndarray, coef: np.ndarray) -> np.ndarray:
        """coef . d w / d q_finger (B, dof) for witnesses W (B, 3) on the finger's links
        ``link`` at samples t: joint m moves a point on link l >= m by w_m x (w - o_m), so the
        row is w_m . ((w - o_m) x coef)."""
        f = s.model.hand.fingers[finger]
        st = chains[finger]
        link = np.minimum(link, f.joints - 1)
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

    def _object_box(self) -> tuple[np.ndarray, np.ndarray]:
        """The object's bounding box in its own frame (centre, half extents): a tighter
        broad phase than its bounding sphere."""
        if self._box is None:
            g = self.object_geom
            g.computeLocalAABB()
            lo = np.array(g.aabb_local.min_, dtype=float)
            hi = np.array(g.aabb_local.max_, dtype=float)
            self._box = (0.5 * (lo + hi), 0.5 * (hi - lo))
        return self._box

    def evaluate(self, s: WholeHandState, jac: bool) -> Residual:
        m = s.model
        fs = s.floating
        fm = m.floating
        Rb, bp = m.base_R, m.base_p
        slices = m.hand.q_slices()
        smp = Samples.between(m.T, self.substeps)
        K = len(smp)
        if self.substeps:
            qs = smp.mix(s.q)
            chains = [finger_fk(f, qs[:, sl]) for f, sl in zip(m.hand.fingers, slices)]
            delta = smp.mix(fs.delta)
            q_ref = so3.slerp(fm.q_ref[smp.a], fm.q_ref[smp.b], smp.s)
            R_obj = so3.to_matrix(so3.mul(so3.exp(delta), q_ref))
            Jl = so3.left_jacobian(delta)
            p_world = smp.mix(fs.p)
        else:
            chains, R_obj, Jl, p_world = s.chains, fs.Rm, fs.Jl, fs.p
        # every body at every sample: R (K, B, 3, 3), P (K, B, 3)
        bodies = col.chain_bodies(m.hand.fingers, chains, slice(None))
        obs_pairs, ia, ib = self._pairs(m, bodies)
        nb = len(bodies)
        R = np.stack([b.R for b in bodies], axis=1)
        P = np.stack([b.p for b in bodies], axis=1)
        rad = np.array([b.radius for b in bodies])
        fin = np.array([b.finger for b in bodies])
        lnk = np.array([b.link for b in bodies])
        geoms = [b.geom for b in bodies]
        per_sample = len(ia) + nb + len(obs_pairs)
        p_obj = (p_world - bp) @ Rb  # (K, 3), palm frame
        R_op = np.einsum("ba,kbc->kac", Rb, R_obj)  # the object's orientation, palm frame
        # near pairs, in chunks of (rows, Contacts, body A, body B or -1, on the object, k)
        chunks: list[tuple] = []
        # finger bodies against each other: bounding spheres, then collision.contacts
        kk, ii = np.nonzero(np.linalg.norm(P[:, ia] - P[:, ib], axis=2)
                            <= rad[ia] + rad[ib] + m.eps)
        A, B = ia[ii], ib[ii]
        chunks.append((kk * per_sample + ii,
                       col.contacts([geoms[a] for a in A], R[kk, A], P[kk, A],
                                    [geoms[b] for b in B], R[kk, B], P[kk, B]),
                       A, B, False, kk))
        # against the object: its bounding box and sphere
        box_c, box_h = self._object_box()
        loc = np.einsum("kac,kba->kbc", R_op, P - p_obj[:, None]) - box_c
        out = np.linalg.norm(np.maximum(np.abs(loc) - box_h, 0.0), axis=2)
        near_obj = (out <= rad + m.eps) & (np.linalg.norm(P - p_obj[:, None], axis=2)
                                           <= rad + self.object_radius + m.eps)
        kk, aa = np.nonzero(near_obj)
        chunks.append((kk * per_sample + len(ia) + aa,
                       col.contacts([geoms[a] for a in aa], R[kk, aa], P[kk, aa],
                                    self.object_geom, R_op[kk], p_obj[kk]),
                       aa, np.full(len(kk), -1), True, kk))
        # against the palm, the table, fixed obstacles (fixed in the palm frame)
        if obs_pairs:
            ob_a = np.array([a for a, _ in obs_pairs])
            near_fix = np.stack([~ob.far(P[:, a], rad[a], m.eps) for a, ob in obs_pairs],
                                axis=1)  # (K, pairs)
            kk, ii = np.nonzero(near_fix)
            aa = ob_a[ii]
            chunks.append((kk * per_sample + len(ia) + nb + ii,
                           col.contacts([geoms[a] for a in aa], R[kk, aa], P[kk, aa],
                                        [obs_pairs[i][1].geom for i in ii],
                                        np.broadcast_to(np.eye(3), (len(kk), 3, 3)),
                                        np.zeros((len(kk), 3))),
                           aa, np.full(len(kk), -1), False, kk))
        res = np.zeros(K * per_sample)
        tb = TripletBuilder()
        rows = np.concatenate([c[0] for c in chunks])
        if not len(rows):
            return tb.residual(res)
        pen = np.concatenate([c[1].penetration for c in chunks])
        r, d = sqrt_g(pen, m.eps)
        res[rows] = r
        if not jac:
            return tb.residual(res)
        w1 = np.concatenate([c[1].point1 for c in chunks])
        w2 = np.concatenate([c[1].point2 for c in chunks])
        nrm = np.concatenate([c[1].normal for c in chunks]) * d[:, None]
        A = np.concatenate([c[2] for c in chunks])
        B = np.concatenate([c[3] for c in chunks])
        on_obj = np.concatenate([np.full(len(c[0]), c[4]) for c in chunks])
        ks = np.concatenate([c[5] for c in chunks])
        act = d != 0.0
        # body A's witness moves along the normal's penetration, body B's the other way
        other = act & (B >= 0)
        bod = np.concatenate([A[act], B[other]])
        W = np.concatenate([w1[act], w2[other]])
        coef = np.concatenate([nrm[act], -nrm[other]])
        kb = np.concatenate([ks[act], ks[other]])
        rb = np.concatenate([rows[act], rows[other]])
        # a sample's derivative goes (1 - s) to frame a and s to frame b
        split = ((smp.a, 1.0 - smp.s), (smp.b, smp.s))
        for i in np.unique(fin[bod]):
            sel = fin[bod] == i
            blocks = self._link_blocks(s, chains, int(i), lnk[bod[sel]], kb[sel], W[sel],
                                       coef[sel])
            for frame, wgt in split:
                w = wgt[kb[sel]]
                keep = w > 0
                tb.add(rb[sel][keep], m.Q(frame[kb[sel]][keep], slices[int(i)].start),
                       (w[keep, None] * blocks[keep])[:, None, :])
        ob = act & on_obj
        if ob.any():  # the object's witness moves with the object's pose
            n_w = nrm[ob] @ Rb.T
            lever = w2[ob] @ Rb.T + bp - p_world[ks[ob]]
            d_p = -n_w
            d_d = np.einsum("ma,mab->mb", so3.cross(n_w, lever), Jl[ks[ob]])
            L = fm.layout
            for frame, wgt in split:
                w = wgt[ks[ob]]
                keep = w > 0
                fr = frame[ks[ob]][keep]
                tb.add(rows[ob][keep], L.P(fr), (w[keep, None] * d_p[keep])[:, None, :])
                tb.add(rows[ob][keep], L.D(fr), (w[keep, None] * d_d[keep])[:, None, :])
        return tb.residual(res)

