"""The continuous mechanism synthesis of 000 ("Step 2: Mechanism Synthesis").

Variables, per finger (one finger per hand contact of the floating plan): its base position b
on the palm, its joint axes a (unnormalised; a gauge term keeps |a| near 1), its segment
lengths l, the joint angles q at every keyframe, and the contact point u on the fingertip at
every keyframe (an offset from the tip centre in the last link's frame). Keyframe targets are
the floating plan's contact points, in the palm frame.

Terms (000_7e9d3ee881eab68b.txt, "Synthesis Objective Terms"), each a residual with an exact
sparse Jacobian:

    eeTarget                    sqrt(c) (p - p_target)
    fingerContactDistSurface    |u| - r_tip             (u on the fingertip sphere)
    fingerLengthRegularization  l
    fingerMinLengthCost         sqrt(g(l_min - l))
    jointLimits                 sqrt(g(q - q_max)), sqrt(g(q_min - q))
    fingerAcceleration          sqrt(1 - c) p''          (over the keyframe times)
    fingerPositions             b_z, sqrt(g(|b_xy| - R_palm))   (bases on the palm disc)
    axisNorm                    |a| - 1                  (fixes the axes' scale)
    jacNull                     sqrt(c) (f - J alpha) / F    (the part of the planned force f
                                the joints cannot produce; alpha = (J^T J + lambda^2 I)^-1 J^T f)
    torque                      sqrt(c) J^T f / tau_max      (the static joint torques)
    jointVelocityLimits         sqrt(g(|q_{k+1} - q_k| / ((t_{k+1} - t_k) v_max) - (1 - m)))
                                (the drives can move the finger from keyframe to keyframe)
    fingertipFront              sqrt(c) sqrt(g(m - u_x / r_tip))   (contacts on the front
                                hemisphere of the tip)

jacNull enters squared (000 sums the norm itself; the square is smooth at zero and vanishes
where 000's term does). For torque, 000 solves F = X alpha with X's columns the force a unit
torque about each axis would give alone; the static torques J^T f are exact for a serial
finger and are what the whole-hand stage checks against the torque limits, so they are used
here. The collision term comes with the stage.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stages.lib.geometry.penalty import front_residuals, limit_residuals, rate_residuals, sqrt_g
from stages.lib.hands.controllability import null_residual
from stages.lib.hands.kinematics import (finger_fk, morphology_jacobians, point_jacobian,
                                     tip_jacobian_derivatives, tip_point)
from stages.lib.hands.morphology import Finger
from stages.lib.optimisation.cost import Residual, TripletBuilder


@dataclass
class FingerSpec:
    """What stays fixed for one finger during the continuous optimisation."""

    name: str
    joints: int
    base_quat: np.ndarray
    q_min: np.ndarray
    q_max: np.ndarray
    tau_max: np.ndarray
    link_radius: float
    tip_radius: float


@dataclass
class SynthesisModel:
    fingers: list[FingerSpec]
    times: np.ndarray  # (K,) keyframe times
    targets: np.ndarray  # (K, N, 3) contact points, palm frame
    c: np.ndarray  # (K, N) contact activity at the keyframes
    l_min: float
    palm_radius: float
    eps: float  # knot of the penalty g
    forces: np.ndarray | None = None  # (K, N, 3) planned contact forces, palm frame
    force_scale: float = 1.0  # N
    lam: float = 1e-3  # damping of the least-squares force fit (m)
    v_max: float = 6.0  # the joints' speed limit (rad/s)

    @property
    def K(self) -> int:
        return len(self.times)

    @property
    def N(self) -> int:
        return len(self.fingers)

    def offsets(self) -> list[dict[str, int]]:
        """Start of each variable block of each finger in x."""
        out, o = [], 0
        K = self.K
        for f in self.fingers:
            k = f.joints
            blk = {"b": o, "a": o + 3, "l": o + 3 + 3 * k, "q": o + 3 + 4 * k,
                   "u": o + 3 + 4 * k + K * k}
            o = blk["u"] + 3 * K
            blk["end"] = o
            out.append(blk)
        return out

    @property
    def n(self) -> int:
        return self.offsets()[-1]["end"]

    def split(self, x: np.ndarray) -> list[dict[str, np.ndarray]]:
        out = []
        K = self.K
        for f, o in zip(self.fingers, self.offsets()):
            k = f.joints
            out.append({"b": x[o["b"]:o["b"] + 3], "a": x[o["a"]:o["a"] + 3 * k].reshape(k, 3),
                        "l": x[o["l"]:o["l"] + k], "q": x[o["q"]:o["q"] + K * k].reshape(K, k),
                        "u": x[o["u"]:o["u"] + 3 * K].reshape(K, 3)})
        return out

    def join(self, blocks: list[dict[str, np.ndarray]]) -> np.ndarray:
        return np.concatenate([np.concatenate([np.ravel(b["b"]), np.ravel(b["a"]),
                                               np.ravel(b["l"]), np.ravel(b["q"]),
                                               np.ravel(b["u"])]) for b in blocks])

    def finger(self, i: int, v: dict[str, np.ndarray]) -> Finger:
        f = self.fingers[i]
        fin = Finger.__new__(Finger)  # lengths may leave their bounds inside a line search
        fin.name, fin.base_pos, fin.base_quat = f.name, np.asarray(v["b"], float), f.base_quat
        fin.axes = v["a"] / np.linalg.norm(v["a"], axis=1, keepdims=True)
        fin.lengths = np.asarray(v["l"], float)
        fin.q_min, fin.q_max, fin.tau_max = f.q_min, f.q_max, f.tau_max
        fin.link_radius, fin.tip_radius = f.link_radius, f.tip_radius
        fin.source, fin.ratio = np.arange(f.joints), np.ones(f.joints)
        return fin


class SynthesisState:
    """Kinematics of every finger at every keyframe and the derivatives of its contact point."""

    def __init__(self, model: SynthesisModel, x: np.ndarray) -> None:
        self.model = model
        self.vars = model.split(x)
        self.offs = model.offsets()
        self.p, self.R_tip, self.dp, self.chain, self.finger_models = [], [], [], [], []
        for i, v in enumerate(self.vars):
            fin = model.finger(i, v)
            st = finger_fk(fin, v["q"])
            self.chain.append(st)
            self.finger_models.append(fin)
            p = tip_point(st, v["u"])
            mj = morphology_jacobians(fin, v["q"], axes_raw=v["a"], offset_local=v["u"])
            self.p.append(p)
            self.R_tip.append(st.R_tip)
            self.dp.append({"q": point_jacobian(st, p), "b": mj["base_pos"],
                            "a": mj["axes"], "l": mj["lengths"], "u": st.R_tip})
        self._second: dict[int, dict[str, np.ndarray]] = {}

    def jacobian_derivatives(self, i: int) -> dict[str, np.ndarray]:
        """dJ of finger i's contact-point Jacobian (computed on first use)."""
        if i not in self._second:
            v = self.vars[i]
            fin = self.model.finger(i, v)
            self._second[i] = tip_jacobian_derivatives(fin, v["q"], v["a"], v["u"])
        return self._second[i]


def _vec_rows(n: int, width: int) -> np.ndarray:
    return width * np.arange(n)


def _add_point_blocks(tb: TripletBuilder, rows: np.ndarray, o: dict, k: int, d: dict,
                      frames: np.ndarray, scale: np.ndarray) -> None:
    """scale * d p / d x of the contact points at ``frames`` into rows (one 3-row block per
    frame): the morphology columns are shared, q and u are the frame's own."""
    B = len(frames)
    sc = scale[:, None, None]
    tb.add(rows, np.full(B, o["b"]), sc * d["b"][frames])
    tb.add(rows, np.full(B, o["a"]), sc * d["a"][frames].reshape(B, 3, 3 * k))
    tb.add(rows, np.full(B, o["l"]), sc * d["l"][frames])
    tb.add(rows, o["q"] + k * frames, sc * d["q"][frames])
    tb.add(rows, o["u"] + 3 * frames, sc * d["u"][frames])


class EeTarget:
    name = "eeTarget"

    def evaluate(self, s: SynthesisState, jac: bool) -> Residual:
        m = s.model
        K = m.K
        rs, tb, row = [], TripletBuilder(), 0
        for i, (v, o) in enumerate(zip(s.vars, s.offs)):
            w = np.sqrt(np.clip(m.c[:, i], 0.0, 1.0))
            rs.append((w[:, None] * (s.p[i] - m.targets[:, i])).ravel())
            if jac:
                _add_point_blocks(tb, row + _vec_rows(K, 3), o, m.fingers[i].joints, s.dp[i],
                                  np.arange(K), w)
            row += 3 * K
        return tb.residual(np.concatenate(rs))


class FingerContactDistSurface:
    name = "fingerContactDistSurface"

    def evaluate(self, s: SynthesisState, jac: bool) -> Residual:
        m = s.model
        rs, tb, row = [], TripletBuilder(), 0
        for i, (v, o) in enumerate(zip(s.vars, s.offs)):
            norm = np.linalg.norm(v["u"], axis=1)
            rs.append(norm - m.fingers[i].tip_radius)
            if jac:
                unit = v["u"] / np.maximum(norm, 1e-12)[:, None]
                tb.add(row + np.arange(m.K), o["u"] + 3 * np.arange(m.K), unit[:, None, :])
            row += m.K
        return tb.residual(np.concatenate(rs))


class FingerLengthRegularization:
    name = "fingerLengthRegularization"

    def evaluate(self, s: SynthesisState, jac: bool) -> Residual:
        rs, tb, row = [], TripletBuilder(), 0
        for v, o in zip(s.vars, s.offs):
            k = len(v["l"])
            rs.append(v["l"])
            if jac:
                tb.add(row + np.arange(k), o["l"] + np.arange(k), np.ones(k))
            row += k
        return tb.residual(np.concatenate(rs))


class FingerMinLengthCost:
    name = "fingerMinLengthCost"

    def evaluate(self, s: SynthesisState, jac: bool) -> Residual:
        m = s.model
        rs, tb, row = [], TripletBuilder(), 0
        for v, o in zip(s.vars, s.offs):
            k = len(v["l"])
            r, d = sqrt_g(m.l_min - v["l"], m.eps)
            rs.append(r)
            if jac:
                tb.add(row + np.arange(k), o["l"] + np.arange(k), -d)
            row += k
        return tb.residual(np.concatenate(rs))


class JointLimits:
    name = "jointLimits"

    def evaluate(self, s: SynthesisState, jac: bool) -> Residual:
        m = s.model
        rs, tb, row = [], TripletBuilder(), 0
        for i, (v, o) in enumerate(zip(s.vars, s.offs)):
            f = m.fingers[i]
            q = v["q"].ravel()
            r, d = limit_residuals(q, np.tile(f.q_min, m.K), np.tile(f.q_max, m.K), m.eps)
            rs.append(r)
            if jac:
                cols = o["q"] + np.arange(len(q))
                tb.add(row + np.arange(len(r)), np.concatenate([cols, cols]), d)
            row += len(r)
        return tb.residual(np.concatenate(rs))


def keyframe_second_difference(t: np.ndarray) -> np.ndarray:
    """Coefficients (K-2, 3) of p'' at interior keyframes with uneven spacing."""
    h0 = t[1:-1] - t[:-2]
    h1 = t[2:] - t[1:-1]
    return np.stack([2 / (h0 * (h0 + h1)), -2 / (h0 * h1), 2 / (h1 * (h0 + h1))], axis=1)


class FingerAcceleration:
    """(1 - c) p'': a lifted finger moves smoothly to its next contact."""

    name = "fingerAcceleration"

    def evaluate(self, s: SynthesisState, jac: bool) -> Residual:
        m = s.model
        K = m.K
        if K < 3:
            return TripletBuilder().residual(np.zeros(0))
        coef = keyframe_second_difference(m.times)
        rs, tb, row = [], TripletBuilder(), 0
        for i, (v, o) in enumerate(zip(s.vars, s.offs)):
            w = np.sqrt(np.clip(1.0 - m.c[1:-1, i], 0.0, 1.0))
            P = s.p[i]
            acc = coef[:, 0, None] * P[:-2] + coef[:, 1, None] * P[1:-1] + coef[:, 2, None] * P[2:]
            rs.append((w[:, None] * acc).ravel())
            if jac:
                rows = row + _vec_rows(K - 2, 3)
                for off in range(3):
                    _add_point_blocks(tb, rows, o, m.fingers[i].joints, s.dp[i],
                                      np.arange(K - 2) + off, w * coef[:, off])
            row += 3 * (K - 2)
        return tb.residual(np.concatenate(rs))


class FingerPositions:
    """||proj_base(b) - b||: bases on the palm disc (plane z = 0 of the palm frame, radius R)."""

    name = "fingerPositions"

    def evaluate(self, s: SynthesisState, jac: bool) -> Residual:
        m = s.model
        rs, tb, row = [], TripletBuilder(), 0
        for v, o in zip(s.vars, s.offs):
            b = v["b"]
            rho = float(np.hypot(b[0], b[1]))
            r_out, d_out = sqrt_g(np.array([rho - m.palm_radius]), m.eps)
            rs.append(np.concatenate([[b[2]], r_out]))
            if jac:
                tb.add(np.array([row]), np.array([o["b"] + 2]), np.ones(1))
                radial = np.array([b[0], b[1], 0.0]) / max(rho, 1e-12)
                tb.add(np.array([row + 1]), np.array([o["b"]]), (d_out[0] * radial)[None, None])
            row += 2
        return tb.residual(np.concatenate(rs))


class AxisNorm:
    name = "axisNorm"

    def evaluate(self, s: SynthesisState, jac: bool) -> Residual:
        rs, tb, row = [], TripletBuilder(), 0
        for v, o in zip(s.vars, s.offs):
            a = v["a"]
            k = len(a)
            n = np.linalg.norm(a, axis=1)
            rs.append(n - 1.0)
            if jac:
                tb.add(row + np.arange(k), o["a"] + 3 * np.arange(k), (a / n[:, None])[:, None])
            row += k
        return tb.residual(np.concatenate(rs))


def _controllability_blocks(s: SynthesisState, i: int):
    """For finger i at every keyframe: J, f, and dJ split by variable block."""
    m = s.model
    K, k = m.K, m.fingers[i].joints
    J = s.dp[i]["q"]  # (K, 3, k)
    f = m.forces[:, i]  # (K, 3)
    D = s.jacobian_derivatives(i)
    dJ_a = D["a"].reshape(K, 3, k, 3 * k)
    return J, f, {"a": dJ_a, "l": D["l"], "q": D["q"], "u": D["u"]}


def _place(tb: TripletBuilder, rows: np.ndarray, o: dict, K: int, k: int,
           blocks: dict[str, np.ndarray]) -> None:
    """Jacobian blocks (K, r, P) of a per-keyframe residual into the finger's columns."""
    tb.add(rows, np.full(K, o["a"]), blocks["a"])
    tb.add(rows, np.full(K, o["l"]), blocks["l"])
    tb.add(rows, o["q"] + k * np.arange(K), blocks["q"])
    tb.add(rows, o["u"] + 3 * np.arange(K), blocks["u"])


class JacNull:
    name = "jacNull"

    def evaluate(self, s: SynthesisState, jac: bool) -> Residual:
        m = s.model
        K = m.K
        rs, tb, row = [], TripletBuilder(), 0
        for i, o in enumerate(s.offs):
            k = m.fingers[i].joints
            J, f, dJ = _controllability_blocks(s, i)
            w = np.sqrt(np.clip(m.c[:, i], 0.0, 1.0)) / m.force_scale
            nr = null_residual(J, f, m.lam)
            rs.append((w[:, None] * nr.res).ravel())
            if jac:
                blocks = {name: w[:, None, None] * nr.d_param(D) for name, D in dJ.items()}
                _place(tb, row + 3 * np.arange(K), o, K, k, blocks)
            row += 3 * K
        return tb.residual(np.concatenate(rs))


class Torque:
    name = "torque"

    def evaluate(self, s: SynthesisState, jac: bool) -> Residual:
        m = s.model
        K = m.K
        rs, tb, row = [], TripletBuilder(), 0
        for i, o in enumerate(s.offs):
            spec = m.fingers[i]
            k = spec.joints
            J, f, dJ = _controllability_blocks(s, i)
            w = np.sqrt(np.clip(m.c[:, i], 0.0, 1.0))[:, None] / spec.tau_max[None, :]
            rs.append((w * np.einsum("baj,ba->bj", J, f)).ravel())
            if jac:
                blocks = {name: w[:, :, None] * np.einsum("bajp,ba->bjp", D, f)
                          for name, D in dJ.items()}
                _place(tb, row + k * np.arange(K), o, K, k, blocks)
            row += k * K
        return tb.residual(np.concatenate(rs))


class JointVelocityLimits:
    name = "jointVelocityLimits"

    def evaluate(self, s: SynthesisState, jac: bool) -> Residual:
        m = s.model
        rs, tb, row = [], TripletBuilder(), 0
        if m.K < 2:
            return tb.residual(np.zeros(0))
        h = np.diff(m.times)
        for i, (v, o) in enumerate(zip(s.vars, s.offs)):
            k = m.fingers[i].joints
            scale = 1.0 / (h[:, None] * m.v_max)  # (K-1, 1)
            x = ((v["q"][1:] - v["q"][:-1]) * scale).ravel()
            r, d = rate_residuals(x)
            rs.append(r)
            if jac:
                n = len(x)
                kk = np.repeat(np.arange(m.K - 1), k)
                a = np.tile(np.arange(k), m.K - 1)
                sc = np.repeat(scale[:, 0], k)
                for frame, coef in ((kk, -1.0), (kk + 1, 1.0)):
                    cols = o["q"] + k * frame + a
                    tb.add(row + np.arange(n), cols, (d[:n] * coef * sc)[:, None, None])
                    tb.add(row + n + np.arange(n), cols, (d[n:] * coef * sc)[:, None, None])
            row += len(r)
        return tb.residual(np.concatenate(rs))


class FingertipFront:
    name = "fingertipFront"

    def evaluate(self, s: SynthesisState, jac: bool) -> Residual:
        m = s.model
        rs, tb, row = [], TripletBuilder(), 0
        for i, (v, o) in enumerate(zip(s.vars, s.offs)):
            w = np.sqrt(np.clip(m.c[:, i], 0.0, 1.0))
            r, d = front_residuals(v["u"][:, 0], m.fingers[i].tip_radius)
            rs.append(w * r)
            if jac:
                blk = np.zeros((m.K, 1, 3))
                blk[:, 0, 0] = w * d
                tb.add(row + np.arange(m.K), o["u"] + 3 * np.arange(m.K), blk)
            row += m.K
        return tb.residual(np.concatenate(rs))


TERMS = {cls.name: cls for cls in (EeTarget, FingerContactDistSurface,
                                    FingerLengthRegularization, FingerMinLengthCost,
                                    JointLimits, FingerAcceleration, FingerPositions, AxisNorm,
                                    JacNull, Torque, JointVelocityLimits, FingertipFront)}
