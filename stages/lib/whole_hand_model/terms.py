"""The terms of 000's whole-hand optimisation (000_7e9d3ee881eab68b.txt, "Step 3: Whole Hand
Optimization"), each a residual with an exact sparse Jacobian:

    (every floating term)        on the floating variables, as in stages.lib.floating_model.terms
    ci_finger                    c (p_finger - r_object)         the fingertip point is the
                                 contact point (both in the world)
    fingertipSurface             |u| - r_tip                     u on the fingertip sphere
    fingerFrictionCone           sqrt(c exp(alpha (||f_t|| - mu f_n))) about the fingertip's
                                 normal R_tip u/|u| (the force pushes out of the fingertip)
    jacNull                      c (f - J alpha) / F,  alpha = (J^T J + lambda^2 I)^-1 J^T f
    torque                       c J^T f / tau_max
    fingerAcceleration           (1 - c) p''                     lifted fingers move smoothly
    jointLimits                  sqrt(g(q - q_max)), sqrt(g(q_min - q))
    ci_object_slippage           c_t c_{t-1} |f_t| / F (r_t - r_{t-1}) / dt   (slip on the object)
    ci_finger_slippage           c_t c_{t-1} |f_t| / F (u_t - u_{t-1}) / dt   (slip on the tip)
    jointAcceleration            q''  (a small smoothing of the joint trajectories; not in 000)
    jointVelocityLimits          sqrt(g(|q_{t+1} - q_t| / (dt v_max) - (1 - m)))   the drive's
    jointAccelerationLimits      sqrt(g(|q''| / a_max - (1 - m)))                  rate limits
    fingertipFront               c sqrt(g(m - u_x / r_tip))    contacts on the tip's front
                                 hemisphere (+x of the last link)
    noSlip                       c_t c_{t+1} (d_object - d_finger) / (dt v_ref): the relative
                                 displacement over a step of the two material points in
                                 contact at t (rolling moves the contact on both surfaces
                                 alike and leaves it second-order small; sliding does not)

The rate and front-surface terms keep a margin m inside their bars (``RATE_MARGIN``,
``FRONT_MARGIN``) so that the penalties' soft knots leave the bars held; joint rates assume
the hand at rest before and after the plan.

000's slippage terms are ||c f||^2 ||e'||^2; the residual c |f| e' squares to exactly that
(|f| smoothed by eps_f). The collision term is in ``collision_term``. c is held at the plan's
0/1 values, so sqrt(c) = c.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from stages.lib.floating_model.bars import JOINT_STEP_MAX_DEG
from stages.lib.floating_model.terms import TERMS as FLOATING_TERMS
from stages.lib.geometry import so3
from stages.lib.geometry.penalty import front_residuals, limit_residuals, rate_residuals
from stages.lib.hands.controllability import null_residual
from stages.lib.hands.kinematics import point_jacobian, tip_jacobian_derivatives
from stages.lib.optimisation.cost import Residual, TripletBuilder
from stages.lib.whole_hand_model.problem import (ContactKinematics, WholeHandState, coupling_matrix)


class OnFloating:
    """A floating term evaluated on the floating part of the whole-hand state."""

    def __init__(self, term: Any) -> None:
        self.term = term
        self.name = term.name

    def evaluate(self, s: WholeHandState, jac: bool) -> Residual:
        return self.term.evaluate(s.floating, jac)


def _point_blocks(tb: TripletBuilder, s: WholeHandState, j: int, ck: ContactKinematics,
                  rows: np.ndarray, t: np.ndarray, scale: np.ndarray) -> None:
    """scale * d p_tj / d (q_t, u_tj) into 3-row blocks at ``rows``."""
    m = s.model
    sc = scale[:, None, None]
    tb.add(rows, m.Q(t, ck.cols[0]), sc * ck.J[t])
    tb.add(rows, m.U(t, j), sc * ck.R_tip[t])


class CiFinger:
    name = "ci_finger"

    def evaluate(self, s: WholeHandState, jac: bool) -> Residual:
        m = s.model
        fs = s.floating
        rs, tb, row = [], TripletBuilder(), 0
        for j, ck in enumerate(s.contacts):
            t = np.flatnonzero(m.c[:, j] > 0)
            w = m.c[t, j]
            rs.append((w[:, None] * (ck.p[t] - fs.w[t, j])).ravel())
            if jac and len(t):
                rows = row + 3 * np.arange(len(t))
                _point_blocks(tb, s, j, ck, rows, t, w)
                fs.world_point_jac(tb, rows, t, np.full(len(t), j), -w)
            row += 3 * len(t)
        return tb.residual(np.concatenate(rs) if rs else np.zeros(0))


class FingertipSurface:
    name = "fingertipSurface"

    def evaluate(self, s: WholeHandState, jac: bool) -> Residual:
        m = s.model
        T = m.T
        rs, tb = [], TripletBuilder()
        for j, ck in enumerate(s.contacts):
            r_tip = m.hand.fingers[ck.finger].tip_radius
            norm = np.linalg.norm(ck.u, axis=1)
            rs.append(norm - r_tip)
            if jac:
                unit = ck.u / np.maximum(norm, 1e-12)[:, None]
                tb.add(j * T + np.arange(T), m.U(np.arange(T), j), unit[:, None, :])
        return tb.residual(np.concatenate(rs) if rs else np.zeros(0))


def _tip_axis(ck: ContactKinematics) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The fingertip's outward normal at the contact (T, 3, world) and its derivatives with
    respect to q (T, 3, dof) and u (T, 3, 3)."""
    nu = np.linalg.norm(ck.u, axis=1)
    unit = ck.u / np.maximum(nu, 1e-12)[:, None]
    a = np.einsum("tab,tb->ta", ck.R_tip, unit)
    da_dq = so3.cross(ck.axes.transpose(0, 2, 1), a[:, None, :]).transpose(0, 2, 1)
    proj = (np.eye(3) - unit[:, :, None] * unit[:, None, :]) / np.maximum(nu, 1e-12)[:, None,
                                                                                      None]
    da_du = ck.R_tip @ proj
    return a, da_dq, da_du


class FingerFrictionCone:
    name = "fingerFrictionCone"

    def evaluate(self, s: WholeHandState, jac: bool) -> Residual:
        m = s.model
        fm = m.floating
        fl = fm.layout
        rs, tb, row = [], TripletBuilder(), 0
        for j, ck in enumerate(s.contacts):
            t = np.flatnonzero(m.c[:, j] > 0)
            if not len(t):
                continue
            a, da_dq, da_du = _tip_axis(ck)
            a, da_dq, da_du = a[t], da_dq[t], da_du[t]
            f = s.floating.f[t, j]
            fn = np.einsum("ta,ta->t", f, a)
            tn = np.sqrt(np.maximum(np.einsum("ta,ta->t", f, f) - fn**2, 0.0) + fm.eps_f**2)
            mu = float(fm.mu[j])
            arg = fm.alpha * (tn - mu * fn)
            res = m.c[t, j] * np.exp(0.5 * np.minimum(arg, 60.0))
            rs.append(res)
            if jac:
                rows = row + np.arange(len(t))
                drho = np.where(arg >= 60.0, 0.0, 0.5 * fm.alpha * res)
                ds_df = (f - fn[:, None] * a) / tn[:, None] - mu * a
                tb.add(rows, fl.F(t, j), (drho[:, None] * ds_df)[:, None, :])
                g = (drho[:, None] * (-(fn / tn + mu)[:, None] * f))[:, None, :]  # d/d axis
                tb.add(rows, m.Q(t, ck.cols[0]), g @ da_dq)
                tb.add(rows, m.U(t, j), g @ da_du)
            row += len(t)
        return tb.residual(np.concatenate(rs) if rs else np.zeros(0))


def _jacobian_derivatives(s: WholeHandState, ck: ContactKinematics) -> dict[str, np.ndarray]:
    """d J_palm / d q (T, 3, dof, dof) and / d u (T, 3, dof, 3), coupled joints included."""
    cache = s.__dict__.setdefault("_dJ", {})
    if ck.finger not in cache:
        f = s.model.hand.fingers[ck.finger]
        C = coupling_matrix(f)
        theta = f.joint_angles(s.q[:, ck.cols])
        D = tip_jacobian_derivatives(f, theta, f.axes, ck.u)
        cache[ck.finger] = {"q": np.einsum("tajm,jA,mB->taAB", D["q"], C, C),
                            "u": np.einsum("tajc,jA->taAc", D["u"], C)}
    return cache[ck.finger]


def _force_palm(s: WholeHandState, j: int) -> np.ndarray:
    return s.floating.f[:, j] @ s.model.base_R  # R_b^T f


class JacNull:
    name = "jacNull"

    def evaluate(self, s: WholeHandState, jac: bool) -> Residual:
        m = s.model
        fl = m.floating.layout
        T = m.T
        rs, tb, row = [], TripletBuilder(), 0
        for j, ck in enumerate(s.contacts):
            w = m.c[:, j] / m.floating.force_scale
            nr = null_residual(ck.J_palm, _force_palm(s, j), m.lam)
            rs.append((w[:, None] * nr.res).ravel())
            if jac:
                rows = row + 3 * np.arange(T)
                tb.add(rows, fl.F(np.arange(T), j),
                       w[:, None, None] * nr.d_force() @ m.base_R.T)
                D = _jacobian_derivatives(s, ck)
                for name, cols in (("q", m.Q(np.arange(T), ck.cols[0])),
                                   ("u", m.U(np.arange(T), j))):
                    tb.add(rows, cols, w[:, None, None] * nr.d_param(D[name]))
            row += 3 * T
        return tb.residual(np.concatenate(rs) if rs else np.zeros(0))


class Torque:
    name = "torque"

    def evaluate(self, s: WholeHandState, jac: bool) -> Residual:
        m = s.model
        fl = m.floating.layout
        T = m.T
        rs, tb, row = [], TripletBuilder(), 0
        for j, ck in enumerate(s.contacts):
            fin = m.hand.fingers[ck.finger]
            J = ck.J_palm
            k = J.shape[2]
            f = _force_palm(s, j)
            w = m.c[:, j, None] / fin.tau_max[None, :]  # (T, dof)
            rs.append((w * np.einsum("taj,ta->tj", J, f)).ravel())
            if jac:
                rows = row + k * np.arange(T)
                tb.add(rows, fl.F(np.arange(T), j),
                       w[:, :, None] * np.einsum("taj,ab->tjb", J, m.base_R.T))
                D = _jacobian_derivatives(s, ck)
                tb.add(rows, m.Q(np.arange(T), ck.cols[0]),
                       w[:, :, None] * np.einsum("tajp,ta->tjp", D["q"], f))
                tb.add(rows, m.U(np.arange(T), j),
                       w[:, :, None] * np.einsum("tajp,ta->tjp", D["u"], f))
            row += k * T
        return tb.residual(np.concatenate(rs) if rs else np.zeros(0))


class FingerAcceleration:
    name = "fingerAcceleration"

    def evaluate(self, s: WholeHandState, jac: bool) -> Residual:
        m = s.model
        T = m.T
        if T < 3:
            return TripletBuilder().residual(np.zeros(0))
        dt2 = m.floating.dt**2
        t = np.arange(1, T - 1)
        rs, tb, row = [], TripletBuilder(), 0
        for j, ck in enumerate(s.contacts):
            w = np.sqrt(np.clip(1.0 - m.c[t, j], 0.0, 1.0))
            acc = (ck.p[t + 1] - 2 * ck.p[t] + ck.p[t - 1]) / dt2
            rs.append((w[:, None] * acc).ravel())
            if jac:
                rows = row + 3 * np.arange(len(t))
                for off, coef in ((-1, 1.0), (0, -2.0), (1, 1.0)):
                    _point_blocks(tb, s, j, ck, rows, t + off, w * coef / dt2)
            row += 3 * len(t)
        return tb.residual(np.concatenate(rs) if rs else np.zeros(0))


class JointLimits:
    name = "jointLimits"

    def evaluate(self, s: WholeHandState, jac: bool) -> Residual:
        m = s.model
        hand = m.hand
        q = s.q.ravel()
        r, d = limit_residuals(q, np.tile(hand.q_min, m.T), np.tile(hand.q_max, m.T), m.eps)
        tb = TripletBuilder()
        if jac:
            cols = m.n_floating + np.arange(len(q))
            tb.add(np.arange(len(r)), np.concatenate([cols, cols]), d)
        return tb.residual(r)


class JointAcceleration:
    name = "jointAcceleration"

    def evaluate(self, s: WholeHandState, jac: bool) -> Residual:
        m = s.model
        T, nq = m.T, m.nq
        if T < 3:
            return TripletBuilder().residual(np.zeros(0))
        dt2 = m.floating.dt**2
        q = s.q
        res = ((q[2:] - 2 * q[1:-1] + q[:-2]) / dt2).ravel()
        tb = TripletBuilder()
        if jac:
            t = np.arange(1, T - 1)
            rows = nq * (t - 1)
            eye = np.broadcast_to(np.eye(nq), (len(t), nq, nq))
            for off, coef in ((-1, 1.0), (0, -2.0), (1, 1.0)):
                tb.add(rows, m.Q(t + off), coef / dt2 * eye)
        return tb.residual(res)


#: relative material-point speed that counts as one unit of the no-slip residual
SLIP_SPEED = 0.01  # m/s


def _rate_rows(q: np.ndarray, dt: float, order: int) -> tuple[np.ndarray, list]:
    """Finite differences of q (T, nq): the speeds (T-1, nq) for order 1, the accelerations
    (T, nq) with the hand at rest before and after the plan for order 2; and their stencils
    as (frame offsets, coefficients) per output row t."""
    T = len(q)
    if order == 1:
        return (q[1:] - q[:-1]) / dt, [(np.arange(T - 1), -1.0 / dt),
                                       (np.arange(1, T), 1.0 / dt)]
    qp = np.vstack([q[:1], q, q[-1:]])
    prev = np.maximum(np.arange(T) - 1, 0)
    nxt = np.minimum(np.arange(T) + 1, T - 1)
    return ((qp[2:] - 2 * qp[1:-1] + qp[:-2]) / dt**2,
            [(prev, 1.0 / dt**2), (np.arange(T), -2.0 / dt**2), (nxt, 1.0 / dt**2)])


class _RateLimits(ABC):
    """sqrt(g(|d^k q| / limit - (1 - RATE_MARGIN))) on both signs, every coordinate; the two
    rate terms differ in the order k of the difference and in the limit."""

    name = ""
    order = 1

    @abstractmethod
    def limit(self, s: WholeHandState) -> np.ndarray:
        """The limit of each coordinate (nq,)."""

    def evaluate(self, s: WholeHandState, jac: bool) -> Residual:
        m = s.model
        T, nq = m.T, m.nq
        tb = TripletBuilder()
        if T < 2:
            return tb.residual(np.zeros(0))
        rate, stencil = _rate_rows(s.q, m.floating.dt, self.order)
        lim = self.limit(s)[None, :]
        x = (rate / lim).ravel()
        r, d = rate_residuals(x)
        if jac:
            n = len(x)
            inv = np.tile(1.0 / lim[0], len(rate))
            for frames, coef in stencil:
                cols = m.Q(np.repeat(frames, nq), np.tile(np.arange(nq), len(rate)))
                dx = coef * inv
                tb.add(np.arange(n), cols, (d[:n] * dx)[:, None, None])
                tb.add(n + np.arange(n), cols, (d[n:] * dx)[:, None, None])
        return tb.residual(r)


class JointVelocityLimits(_RateLimits):
    name = "jointVelocityLimits"
    order = 1

    def limit(self, s):
        # the drive's limit, or the largest turn in one frame if that is less
        return np.minimum(s.model.hand.v_max,
                          np.radians(JOINT_STEP_MAX_DEG) / s.model.floating.dt)


class JointAccelerationLimits(_RateLimits):
    name = "jointAccelerationLimits"
    order = 2

    def limit(self, s):
        return s.model.hand.a_max


class FingertipFront:
    name = "fingertipFront"

    def evaluate(self, s: WholeHandState, jac: bool) -> Residual:
        m = s.model
        rs, tb, row = [], TripletBuilder(), 0
        for j, ck in enumerate(s.contacts):
            fin = m.hand.fingers[ck.finger]
            if fin.tip_surface != "hemisphere":  # a sphere is usable all round
                continue
            t = np.flatnonzero(m.c[:, j] > 0)
            r, d = front_residuals(ck.u[t, 0], fin.tip_radius)
            w = m.c[t, j]
            rs.append(w * r)
            if jac and len(t):
                blk = np.zeros((len(t), 1, 3))
                blk[:, 0, 0] = w * d
                tb.add(row + np.arange(len(t)), m.U(t, j), blk)
            row += len(t)
        return tb.residual(np.concatenate(rs) if rs else np.zeros(0))


class NoSlip:
    """The relative displacement over step t -> t+1 of the material points in contact at t:
    the object's, p + R r_tj, carried by the object's motion, minus the fingertip's,
    R_b (tip + R_tip u_tj) + b, carried by the finger's."""

    name = "noSlip"

    def evaluate(self, s: WholeHandState, jac: bool) -> Residual:
        m = s.model
        fm, fs = m.floating, s.floating
        L = fm.layout
        hand = m.hand
        Rb = m.base_R
        rs, tb, row = [], TripletBuilder(), 0
        k = 1.0 / (fm.dt * SLIP_SPEED)
        for j, ck in enumerate(s.contacts):
            t = np.flatnonzero((m.c[1:, j] > 0) & (m.c[:-1, j] > 0))
            if not len(t):
                continue
            w = k * m.c[t, j] * m.c[t + 1, j]
            st = s.chains[ck.finger]
            f = hand.fingers[ck.finger]
            r = fs.r[t, j]
            Rr1 = np.einsum("tab,tb->ta", fs.Rm[t + 1], r)
            obj = (fs.p[t + 1] + Rr1) - fs.w[t, j]
            # the fingertip's material point of frame t, where the finger takes it at t+1
            u = ck.u[t]
            p1_palm = st.tip[t + 1] + np.einsum("tab,tb->ta", st.R_tip[t + 1], u)
            fin = (p1_palm @ Rb.T + m.base_p) - ck.p[t]
            rs.append((w[:, None] * (obj - fin)).ravel())
            if jac:
                rows = row + 3 * np.arange(len(t))
                W = w[:, None, None]
                eye = np.broadcast_to(np.eye(3), (len(t), 3, 3))
                tb.add(rows, L.P(t + 1), W * eye)
                tb.add(rows, L.D(t + 1), W * (-so3.skew(Rr1) @ fs.Jl[t + 1]))
                tb.add(rows, L.R(t, j), W * (fs.Rm[t + 1] - fs.Rm[t]))
                tb.add(rows, L.P(t), -W * eye)
                tb.add(rows, L.D(t), W * (so3.skew(fs.Rr[t, j]) @ fs.Jl[t]))
                # the finger's point at t+1 (q_{t+1}, u_t) and at t (q_t, u_t)
                full = np.zeros((m.T, 3))
                full[t + 1] = p1_palm
                J1 = point_jacobian(st, full, f)[t + 1]
                tb.add(rows, m.Q(t + 1, ck.cols[0]), -W * (Rb @ J1))
                tb.add(rows, m.U(t, j), -W * (Rb @ st.R_tip[t + 1] - ck.R_tip[t]))
                tb.add(rows, m.Q(t, ck.cols[0]), W * ck.J[t])
            row += 3 * len(t)
        return tb.residual(np.concatenate(rs) if rs else np.zeros(0))


class _Slippage(ABC):
    """c_t c_{t-1} |f_t| / F (x_t - x_{t-1}) / dt for a contact's point x on one surface;
    the two slippage terms differ only in which point that is."""

    name = ""

    @abstractmethod
    def columns(self, s: WholeHandState, t: np.ndarray, j: int) -> np.ndarray:
        """Columns of x_tj in the variable vector (first of three)."""

    @abstractmethod
    def points(self, s: WholeHandState, j: int) -> np.ndarray:
        """x_tj over every frame (T, 3)."""

    def evaluate(self, s: WholeHandState, jac: bool) -> Residual:
        m = s.model
        fm = m.floating
        T = m.T
        t = np.arange(1, T)
        rs, tb, row = [], TripletBuilder(), 0
        for j in range(m.Nh):
            a = m.c[t, j] * m.c[t - 1, j]
            f = s.floating.f[t, j]
            nf = np.sqrt(np.einsum("ta,ta->t", f, f) + fm.eps_f**2)
            mag = nf / fm.force_scale
            x = self.points(s, j)
            d = (x[t] - x[t - 1]) / fm.dt
            rs.append(((a * mag)[:, None] * d).ravel())
            if jac:
                rows = row + 3 * np.arange(len(t))
                tb.add(rows, fm.layout.F(t, j),
                       (a / (fm.force_scale * nf))[:, None, None] * d[:, :, None] * f[:, None, :])
                eye = np.broadcast_to(np.eye(3), (len(t), 3, 3))
                k = (a * mag / fm.dt)[:, None, None]
                tb.add(rows, self.columns(s, t, j), k * eye)
                tb.add(rows, self.columns(s, t - 1, j), -k * eye)
            row += 3 * len(t)
        return tb.residual(np.concatenate(rs) if rs else np.zeros(0))


class ObjectSlippage(_Slippage):
    name = "ci_object_slippage"

    def columns(self, s, t, j):
        return s.model.floating.layout.R(t, j)

    def points(self, s, j):
        return s.floating.r[:, j]


class FingerSlippage(_Slippage):
    name = "ci_finger_slippage"

    def columns(self, s, t, j):
        return s.model.U(t, j)

    def points(self, s, j):
        return s.u[:, j]


HAND_TERMS = {cls.name: cls for cls in (CiFinger, FingertipSurface, FingerFrictionCone,
                                         JacNull, Torque, FingerAcceleration, JointLimits,
                                         JointAcceleration, ObjectSlippage, FingerSlippage,
                                         JointVelocityLimits, JointAccelerationLimits,
                                         FingertipFront, NoSlip)}


def floating_terms() -> dict[str, OnFloating]:
    return {name: OnFloating(cls()) for name, cls in FLOATING_TERMS.items()}
