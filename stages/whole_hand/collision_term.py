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
from stages.hands.kinematics import finger_fk
from stages.whole_hand.problem import WholeHandState, coupling_matrix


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

    @staticmethod
    def _link_blocks(s: WholeHandState, chains: list, finger: int, items: list) -> np.ndarray:
        """coef . d w / d q_finger (B, dof) for witnesses w on the finger's links: items of
        (link, sample, witness, coef); joint m moves a point on link l >= m by
        w_m x (w - o_m), so the row is w_m . ((w - o_m) x coef)."""
        f = s.model.hand.fingers[finger]
        st = chains[finger]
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
        fm = m.floating
        Rb, bp = m.base_R, m.base_p
        slices = m.hand.q_slices()
        eye = col.transform(np.eye(3), np.zeros(3))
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
        # broad phase for every sample and pair at once: bounding spheres, planes
        near_pair = (np.linalg.norm(P[:, ia] - P[:, ib], axis=2)
                     <= rad[ia] + rad[ib] + m.eps)  # (K, pairs)
        p_obj = (p_world - bp) @ Rb  # (K, 3), palm frame
        near_obj = (np.linalg.norm(P - p_obj[:, None], axis=2)
                    <= rad + self.object_radius + m.eps)  # (K, B)
        near_fix = np.zeros((K, len(obs_pairs)), dtype=bool)
        for k, (a, ob) in enumerate(obs_pairs):
            near_fix[:, k] = ~ob.far(P[:, a], rad[a], m.eps)
        per_sample = len(ia) + nb + len(obs_pairs)
        # near pairs: (row, coal result, body A, body B or None, whether B is the object,
        # sample)
        near: list[tuple] = []
        TA: dict[tuple[int, int], Any] = {}

        def tr(k: int, a: int) -> Any:
            if (k, a) not in TA:
                TA[(k, a)] = col.transform(R[k, a], P[k, a])
            return TA[(k, a)]

        for k, i in zip(*np.nonzero(near_pair)):
            A, B = bodies[ia[i]], bodies[ib[i]]
            near.append((k * per_sample + i, col.query(A.geom, tr(k, ia[i]), B.geom,
                                                       tr(k, ib[i])), A, B, False, k))
        T_obj: dict[int, Any] = {}
        for k, a in zip(*np.nonzero(near_obj)):
            if k not in T_obj:
                T_obj[k] = col.transform(Rb.T @ R_obj[k], p_obj[k])
            near.append((k * per_sample + len(ia) + a,
                         col.query(bodies[a].geom, tr(k, a), self.object_geom, T_obj[k]),
                         bodies[a], None, True, k))
        for k, i in zip(*np.nonzero(near_fix)):
            a, ob = obs_pairs[i]
            near.append((k * per_sample + len(ia) + nb + i,
                         col.query(bodies[a].geom, tr(k, a), ob.geom, eye), bodies[a], None,
                         False, k))
        res = np.zeros(K * per_sample)
        tb = TripletBuilder()
        if not near:
            return tb.residual(res)
        pen = np.array([it[1].penetration for it in near])
        r, d = sqrt_g(pen, m.eps)
        rows = np.array([it[0] for it in near])
        res[rows] = r
        if jac:
            per_finger: dict[int, list] = {}
            obj_rows, obj_k, obj_p, obj_d = [], [], [], []
            for (row, c, A, B, on_obj, k), dk in zip(near, d):
                if dk == 0.0:
                    continue
                per_finger.setdefault(A.finger, []).append((A.link, k, c.point1,
                                                            dk * c.normal, row))
                if B is not None:  # the other body's witness moves the other way
                    per_finger.setdefault(B.finger, []).append((B.link, k, c.point2,
                                                                -dk * c.normal, row))
                elif on_obj:  # the object's witness moves with the object's pose
                    n_w = Rb @ (dk * c.normal)
                    lever = Rb @ c.point2 + bp - p_world[k]
                    obj_rows.append(row)
                    obj_k.append(k)
                    obj_p.append(-n_w)
                    obj_d.append(n_w @ so3.skew(lever) @ Jl[k])
            # a sample's derivative goes (1 - s) to frame a and s to frame b
            split = ((smp.a, 1.0 - smp.s), (smp.b, smp.s))
            for i, items in per_finger.items():
                blocks = self._link_blocks(s, chains, i, items)
                ks = np.array([it[1] for it in items])
                rws = np.array([it[4] for it in items])
                for frame, wgt in split:
                    w = wgt[ks]
                    keep = w > 0
                    tb.add(rws[keep], m.Q(frame[ks][keep], slices[i].start),
                           (w[keep, None] * blocks[keep])[:, None, :])
            if obj_rows:
                L = fm.layout
                ks = np.array(obj_k)
                rws = np.array(obj_rows)
                bp_, bd_ = np.array(obj_p), np.array(obj_d)
                for frame, wgt in split:
                    w = wgt[ks]
                    keep = w > 0
                    tb.add(rws[keep], L.P(frame[ks][keep]), (w[keep, None] * bp_[keep])[:, None, :])
                    tb.add(rws[keep], L.D(frame[ks][keep]), (w[keep, None] * bd_[keep])[:, None, :])
        return tb.residual(res)
