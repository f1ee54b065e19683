"""The residual terms of the floating-contact model (000_7e9d3ee881eab68b.txt, "Step 1:
Floating Optimization Objective Terms"), each on a :class:`~stages.lib.floating_model.problem.FloatingState`
with an exact sparse Jacobian (checked against finite differences in the tests).
"""
from __future__ import annotations

import numpy as np

from stages.lib.floating_model.problem import EZ, FloatingState
from stages.lib.geometry import so3
from stages.lib.optimisation.cost import Residual, TripletBuilder


def _grid(T: int, N: int, mask: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    t, j = np.meshgrid(np.arange(T), np.arange(N), indexing="ij")
    t, j = t.ravel(), j.ravel()
    if mask is not None:
        keep = mask[j]
        t, j = t[keep], j[keep]
    return t, j


class Task:
    """L_task: p(k) - p_goal(k) and the rotation vector of o_goal(k)^* o(k) (whose norm is
    quatdist), over the K goal keyframes, scaled by 1/sqrt(K) as 000's 1/k."""

    name = "task"

    def evaluate(self, s: FloatingState, jac: bool) -> Residual:
        m = s.model
        L = m.layout
        k = m.goal_frames
        K = max(len(k), 1)
        w = 1.0 / np.sqrt(K)
        pos = s.p[k] - m.goal_pos
        rel = so3.mul(so3.conj(m.goal_quat), s.q[k])
        phi = so3.log(rel)
        r = w * np.concatenate([pos, m.rot_scale * phi], axis=1).ravel()
        tb = TripletBuilder()
        if jac:
            rows = 6 * np.arange(len(k))
            tb.add(rows, L.P(k), np.broadcast_to(w * np.eye(3), (len(k), 3, 3)))
            Rg_T = np.swapaxes(so3.to_matrix(m.goal_quat), 1, 2)
            B = so3.left_jacobian_inv(phi) @ Rg_T @ s.Jl[k]
            tb.add(rows + 3, L.D(k), w * m.rot_scale * B)
        return tb.residual(r)


class CeTracking:
    """L_ceTracking: a point fixed on the object follows a path, p_ce(t) - p_target(t)."""

    name = "ceTracking"

    def evaluate(self, s: FloatingState, jac: bool) -> Residual:
        m = s.model
        L = m.layout
        t = m.ce_frames
        Rc = np.einsum("tab,b->ta", s.Rm[t], m.ce_point)
        r = (s.p[t] + Rc - m.ce_target).ravel()
        tb = TripletBuilder()
        if jac and len(t):
            rows = 3 * np.arange(len(t))
            tb.add(rows, L.P(t), np.broadcast_to(np.eye(3), (len(t), 3, 3)))
            tb.add(rows, L.D(t), -so3.skew(Rc) @ s.Jl[t])
        return tb.residual(r)


class LinMomentum:
    """L_linMomentum: sum_i c_i f_i + m g - m x'' (world), every frame, in units of the
    task's force scale (so one set of weights serves a 5 g pencil and a 100 g ball)."""

    name = "linMomentum"

    def evaluate(self, s: FloatingState, jac: bool) -> Residual:
        m = s.model
        L = m.layout
        T, N = m.T, m.N
        k = 1.0 / m.force_scale
        res = k * (np.einsum("tj,tja->ta", s.c, s.f) + m.mass * m.gravity - m.mass * s.acc)
        tb = TripletBuilder()
        if jac:
            t, j = _grid(T, N)
            rows = 3 * t
            tb.add(rows, L.C(t, j), k * s.f[t, j])
            tb.add(rows, L.F(t, j), k * s.c[t, j, None, None] * np.eye(3))
            for frames, coef in s.accel_coeffs():
                tb.add(3 * np.arange(T), L.P(frames),
                       (-k * m.mass * coef)[:, None, None] * np.eye(3))
        return tb.residual(res.ravel())


class AngMomentum:
    """L_angMomentum: sum_i c_i (r_i x f_i,local) - (w x I w + I w') in the object frame,
    divided by the force scale (newton-metres per unit of the task's forces)."""

    name = "angMomentum"

    def evaluate(self, s: FloatingState, jac: bool) -> Residual:
        m = s.model
        L = m.layout
        T, N = m.T, m.N
        k = 1.0 / m.force_scale
        tau = np.einsum("tj,tja->ta", s.c, so3.cross(s.r, s.Fb))
        res = k * (tau - s.Ldot)
        tb = TripletBuilder()
        if jac:
            t, j = _grid(T, N)
            rows = 3 * t
            cj = k * s.c[t, j][:, None, None]
            tb.add(rows, L.C(t, j), k * so3.cross(s.r[t, j], s.Fb[t, j]))
            tb.add(rows, L.R(t, j), -cj * so3.skew(s.Fb[t, j]))
            rx = so3.skew(s.r[t, j])
            RT = np.swapaxes(s.Rm[t], 1, 2)
            tb.add(rows, L.F(t, j), cj * rx @ RT)
            # d Fb / d delta = R^T [f]x J_l
            tb.add(rows, L.D(t), cj * rx @ RT @ so3.skew(s.f[t, j]) @ s.Jl[t])
            s.add_Ldot_jac(tb, 3 * np.arange(T), -k)
        return tb.residual(res.ravel())


class ForceReg:
    """L_forceReg: c_i f_i, in units of the force scale."""

    name = "forceReg"

    def evaluate(self, s: FloatingState, jac: bool) -> Residual:
        m = s.model
        L = m.layout
        k = 1.0 / m.force_scale
        res = (k * s.c[..., None] * s.f).ravel()
        tb = TripletBuilder()
        if jac:
            t, j = _grid(m.T, m.N)
            rows = 3 * (t * m.N + j)
            tb.add(rows, L.C(t, j), k * s.f[t, j])
            tb.add(rows, L.F(t, j), k * s.c[t, j, None, None] * np.eye(3))
        return tb.residual(res)


class KeepContact:
    """A held object stays held: 1 - c_i for every hand contact at every frame. Without it
    a plan without gravity lets fingers go wherever the object can coast on momentum (a
    pinch of a hundredth of a newton, or one finger alone), a plan no hand can perform
    against the smallest disturbance; the table's contacts are left free."""

    name = "keepContact"

    def evaluate(self, s: FloatingState, jac: bool) -> Residual:
        m = s.model
        t, j = _grid(m.T, m.N, ~m.is_env)
        res = 1.0 - s.c[t, j]
        tb = TripletBuilder()
        if jac and len(t):
            tb.add(np.arange(len(t)), m.layout.C(t, j), -np.ones(len(t)))
        return tb.residual(res)


def contact_normals(s: FloatingState) -> tuple[np.ndarray, np.ndarray]:
    """World normals (T, N, 3) of each contact's cone: the object's outward normal at r for
    hand contacts (pointing out of the object; the force on the object pushes inwards, so the
    cone axis is -n), the table's +z for environment contacts (force on the object upwards).
    Returns (axis, is_env); the force must satisfy f . axis >= 0."""
    m = s.model
    n_w = np.einsum("tab,tjb->tja", s.Rm, s.n_b)
    axis = np.where(m.is_env[None, :, None], EZ, -n_w)
    return axis, m.is_env


class FrictionCone:
    """L_frictionCone: sqrt(c_i exp(alpha (||f_t|| - mu f_n)))  (the square root of 000's
    term, so that the cost is the term itself); ||f_t|| smoothed by eps_f, c by eta. f_n is
    along the cone axis: into the object for the hand, up from the table for the environment."""

    name = "frictionCone"

    def evaluate(self, s: FloatingState, jac: bool) -> Residual:
        m = s.model
        L = m.layout
        axis, is_env = contact_normals(s)
        f = s.f
        fn = np.einsum("tja,tja->tj", f, axis)
        ft2 = np.maximum(np.einsum("tja,tja->tj", f, f) - fn**2, 0.0)
        tn = np.sqrt(ft2 + m.eps_f**2)
        mu = m.mu[None, :]
        sarg = np.minimum(m.alpha * (tn - mu * fn), 60.0)
        e = np.exp(0.5 * sarg)
        res = s.sqc * e
        tb = TripletBuilder()
        if jac:
            t, j = _grid(m.T, m.N)
            rows = t * m.N + j
            capped = (m.alpha * (tn - mu * fn) >= 60.0)[t, j]
            drho_ds = np.where(capped, 0.0, 0.5 * m.alpha * res[t, j])
            tb.add(rows, L.C(t, j), e[t, j] / (2 * s.sqc[t, j]))
            ax = axis[t, j]
            ds_df = (f[t, j] - fn[t, j, None] * ax) / tn[t, j, None] - mu[0, j, None] * ax
            tb.add(rows, L.F(t, j), (drho_ds[:, None] * ds_df)[:, None, :])
            ds_dax = -(fn[t, j] / tn[t, j] + mu[0, j])[:, None] * f[t, j]
            hand = ~is_env[j]
            # hand: axis = -R n_b(r): d/d delta = [R n_b]x J_l, d/dr = -R dn_b
            th, jh = t[hand], j[hand]
            n_w = -ax[hand]
            g = (drho_ds[hand, None] * ds_dax[hand])[:, None, :]  # (B, 1, 3)
            tb.add(rows[hand], L.D(th), g @ so3.skew(n_w) @ s.Jl[th])
            tb.add(rows[hand], L.R(th, jh), -(g @ s.Rm[th] @ s.dn_b[th, jh]))
        return tb.residual(res.ravel())


class CiObject:
    """L_ci_object: sqrt(c_i) ||r_proj - r_i|| = sqrt(c_i) |sd(r_i)|: contacts stay on the
    object surface (the signed distance has the outward normal as its exact gradient)."""

    name = "ci_object"

    def evaluate(self, s: FloatingState, jac: bool) -> Residual:
        m = s.model
        L = m.layout
        res = (s.sqc * s.sd).ravel()
        tb = TripletBuilder()
        if jac:
            t, j = _grid(m.T, m.N)
            rows = t * m.N + j
            tb.add(rows, L.C(t, j), s.sd[t, j] / (2 * s.sqc[t, j]))
            tb.add(rows, L.R(t, j), (s.sqc[t, j, None] * s.n_b[t, j])[:, None, :])
        return tb.residual(res)


class CiEnvironment:
    """Environment contacts lie on the table plane while active: sqrt(c) (w_z - h)."""

    name = "ci_environment"

    def evaluate(self, s: FloatingState, jac: bool) -> Residual:
        m = s.model
        t, j = _grid(m.T, m.N, m.is_env)
        gap = s.w[t, j, 2] - m.table_height
        res = s.sqc[t, j] * gap
        tb = TripletBuilder()
        if jac and len(t):
            rows = np.arange(len(t))
            tb.add(rows, m.layout.C(t, j), gap / (2 * s.sqc[t, j]))
            s.world_point_jac(tb, rows, t, j, s.sqc[t, j], pick=EZ[None, :])
        return tb.residual(res)


class FloatingContactAccel:
    """L_floatingContactAccel: second difference of each contact's world position / dt^2."""

    name = "floatingContactAccel"

    def evaluate(self, s: FloatingState, jac: bool) -> Residual:
        m = s.model
        T, N = m.T, m.N
        if T < 3:
            return TripletBuilder().residual(np.zeros(0))
        res = (s.w[2:] - 2 * s.w[1:-1] + s.w[:-2]) / m.dt**2  # (T-2, N, 3)
        tb = TripletBuilder()
        if jac:
            tc, j = _grid(T - 2, N)
            rows = 3 * (tc * N + j)
            for off, coef in ((0, 1.0), (1, -2.0), (2, 1.0)):
                s.world_point_jac(tb, rows, tc + off, j, np.full(len(tc), coef / m.dt**2))
        return tb.residual(res.ravel())


class AccelerationRegularization:
    """L_accelerationRegularization: x''."""

    name = "accelerationRegularization"

    def evaluate(self, s: FloatingState, jac: bool) -> Residual:
        m = s.model
        tb = TripletBuilder()
        if jac:
            for frames, coef in s.accel_coeffs():
                tb.add(3 * np.arange(m.T), m.layout.P(frames), coef[:, None, None] * np.eye(3))
        return tb.residual(s.acc.ravel())


class AngularAccelerationRegularization:
    """L_angularAccelerationRegularization: w x I w + I w' (object frame)."""

    name = "angularAccelerationRegularization"

    def evaluate(self, s: FloatingState, jac: bool) -> Residual:
        tb = TripletBuilder()
        if jac:
            s.add_Ldot_jac(tb, 3 * np.arange(s.model.T), 1.0)
        return tb.residual(s.Ldot.ravel())


class ContactVelocity:
    """Contact-invariant optimisation's contact velocity, c |e_dot|: an active hand contact's
    velocity over the object (object frame), sqrt(c_t + eta) (r_t - r_{t-1}) / dt, in units
    of ``speed_scale``. A hand contact that moves over the object is later a fingertip rolling
    or sliding there, so it must move slowly; a lifted contact (c = 0) moves freely to where
    it lands next. Environment contacts have their own term (:class:`TableCoulomb`)."""

    name = "contactVelocity"

    def evaluate(self, s: FloatingState, jac: bool) -> Residual:
        m = s.model
        L = m.layout
        if m.T < 2:
            return TripletBuilder().residual(np.zeros(0))
        t, j = _grid(m.T - 1, m.N, ~m.is_env)
        t = t + 1
        k = 1.0 / (m.dt * m.speed_scale)
        d = k * (s.r[t, j] - s.r[t - 1, j])
        sq = s.sqc[t, j]
        res = sq[:, None] * d
        tb = TripletBuilder()
        if jac and len(t):
            rows = 3 * np.arange(len(t))
            tb.add(rows, L.C(t, j), d / (2 * sq[:, None]))
            eye = (k * sq)[:, None, None] * np.eye(3)
            tb.add(rows, L.R(t, j), eye)
            tb.add(rows, L.R(t - 1, j), -eye)
        return tb.residual(res.ravel())


class TableCoulomb:
    """Coulomb consistency of a table contact: the object's material point at the contact
    either sticks, or slides with kinetic friction opposing the slide. With v the tangential
    velocity of that material point over the last step (the point r_t of the object, from
    frame t-1 to t, world) and f_xy, f_z the table force's tangential and normal parts,

        sqrt(c_t + eta) (|v|_s f_xy + mu f_z v) / (force_scale speed_scale),

    |v|_s = sqrt(|v|^2 + eps_v^2) - eps_v (smooth, zero at rest). It vanishes when the point
    sticks (v = 0, any static force inside the cone) or when f_xy = -mu f_z v/|v| (on the cone
    edge, opposing the slide), so a passive table can resist the motion but never drive it:
    its friction power f_xy . v is then -mu f_z |v| <= 0."""

    name = "tableCoulomb"

    def evaluate(self, s: FloatingState, jac: bool) -> Residual:
        m = s.model
        L = m.layout
        if m.T < 2 or not m.n_env:
            return TripletBuilder().residual(np.zeros(0))
        t, j = _grid(m.T - 1, m.N, m.is_env)
        t = t + 1
        dt = m.dt
        Rp_r = np.einsum("tab,tb->ta", s.Rm[t - 1], s.r[t, j])  # R_{t-1} r_t
        v = (s.w[t, j] - s.p[t - 1] - Rp_r) / dt  # (B, 3)
        vt = v[:, :2]
        nv = np.sqrt(np.einsum("ba,ba->b", vt, vt) + m.eps_v**2)
        g = nv - m.eps_v
        fxy, fz = s.f[t, j, :2], s.f[t, j, 2]
        mu = m.mu[j]
        sq = s.sqc[t, j]
        k = 1.0 / (m.force_scale * m.speed_scale)
        inner = g[:, None] * fxy + (mu * fz)[:, None] * vt  # (B, 2)
        res = k * sq[:, None] * inner
        tb = TripletBuilder()
        if jac and len(t):
            rows = 2 * np.arange(len(t))
            ks = (k * sq)[:, None, None]
            tb.add(rows, L.C(t, j), k * inner / (2 * sq[:, None]))
            # forces: d/d f_xy = g I2, d/d f_z = mu v_t
            df = np.zeros((len(t), 2, 3))
            df[:, 0, 0] = df[:, 1, 1] = g
            df[:, :, 2] = mu[:, None] * vt
            tb.add(rows, L.F(t, j), ks * df)
            # velocity: d inner / d v_t = f_xy (v_t / |v|_s')^T + mu f_z I2, on x, y of v
            dv = np.zeros((len(t), 2, 3))
            dv[:, :, :2] = (fxy[:, :, None] * (vt / nv[:, None])[:, None, :]
                            + (mu * fz)[:, None, None] * np.eye(2))
            dv = ks * dv / dt
            # v dt = p_t + R_t r_t - p_{t-1} - R_{t-1} r_t
            eye = np.broadcast_to(np.eye(3), (len(t), 3, 3))
            tb.add(rows, L.P(t), dv @ eye)
            tb.add(rows, L.P(t - 1), -(dv @ eye))
            tb.add(rows, L.D(t), dv @ (-so3.skew(s.Rr[t, j]) @ s.Jl[t]))
            tb.add(rows, L.D(t - 1), dv @ (so3.skew(Rp_r) @ s.Jl[t - 1]))
            tb.add(rows, L.R(t, j), dv @ (s.Rm[t] - s.Rm[t - 1]))
        return tb.residual(res.ravel())


TERMS = {cls.name: cls for cls in (Task, CeTracking, LinMomentum, AngMomentum, ForceReg,
                                    FrictionCone, CiObject, CiEnvironment, FloatingContactAccel,
                                    AccelerationRegularization,
                                    AngularAccelerationRegularization, ContactVelocity,
                                    TableCoulomb, KeepContact)}
