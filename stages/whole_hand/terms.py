"""The terms of 000's whole-hand optimisation (000_7e9d3ee881eab68b.txt, "Step 3: Whole Hand
Optimization"), each a residual with an exact sparse Jacobian:

    (every floating term)        on the floating variables, as in stages.contact.terms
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

000's slippage terms are ||c f||^2 ||e'||^2; the residual c |f| e' squares to exactly that
(|f| smoothed by eps_f). The collision term is in ``collision_term``. c is held at the plan's
0/1 values, so sqrt(c) = c.
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from stages.contact.terms import TERMS as FLOATING_TERMS
from stages.geometry import so3
from stages.geometry.penalty import limit_residuals
from stages.hands.controllability import null_residual
from stages.hands.kinematics import tip_jacobian_derivatives
from stages.optim.cost import Residual, TripletBuilder
from stages.whole_hand.problem import (ContactKinematics, WholeHandState, coupling_matrix)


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
                                         JointAcceleration, ObjectSlippage, FingerSlippage)}


def floating_terms() -> dict[str, OnFloating]:
    return {name: OnFloating(cls()) for name, cls in FLOATING_TERMS.items()}
