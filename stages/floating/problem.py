"""The floating-contact problem of 000 ("Step 1"): variables, shared state, residual terms.

State per frame t: object position p_t (world), orientation q_t = exp(delta_t) q_ref,t (a
local rotation vector about a reference that follows the goal path, so the parameterisation
is regular through any rotation; the reference is re-centred between continuation steps), and
per contact j a force f_tj (world), a position r_tj (object frame) and a contact invariant
c_tj in [0, 1]. Contacts are the hand's (the task's ``contacts``) then the environment's
(``environment_contacts``: points on the table, whose friction cone is the table's).

Velocities come from finite differences with the object at rest before the first and after the
last frame: body angular velocity over a step is phi_t / dt with phi_t = log(q_{t-1}^* q_t),
the same vector in the body frames at both ends of the step. Every term is a residual with an
exact sparse Jacobian (checked against finite differences in the tests); the formulas are
000_7e9d3ee881eab68b.txt's, "Step 1: Floating Optimization Objective Terms".
"""
from __future__ import annotations

from dataclasses import dataclass
import numpy as np

from stages.geometry import so3
from stages.geometry.shapes import Shape
from stages.optim.cost import Residual, TripletBuilder

EZ = np.array([0.0, 0.0, 1.0])


@dataclass
class Layout:
    """Where each variable lives in the flat vector x."""

    T: int
    N: int

    @property
    def n(self) -> int:
        return 6 * self.T + 7 * self.T * self.N

    def P(self, t: np.ndarray) -> np.ndarray:
        return 3 * np.asarray(t)

    def D(self, t: np.ndarray) -> np.ndarray:
        return 3 * self.T + 3 * np.asarray(t)

    def F(self, t: np.ndarray, j: np.ndarray) -> np.ndarray:
        return 6 * self.T + 3 * (np.asarray(t) * self.N + np.asarray(j))

    def R(self, t: np.ndarray, j: np.ndarray) -> np.ndarray:
        return 6 * self.T + 3 * self.T * self.N + 3 * (np.asarray(t) * self.N + np.asarray(j))

    def C(self, t: np.ndarray, j: np.ndarray) -> np.ndarray:
        return 6 * self.T + 6 * self.T * self.N + np.asarray(t) * self.N + np.asarray(j)

    def split(self, x: np.ndarray) -> dict[str, np.ndarray]:
        T, N = self.T, self.N
        o = 0
        out = {}
        for name, shape in (("p", (T, 3)), ("delta", (T, 3)), ("f", (T, N, 3)),
                            ("r", (T, N, 3)), ("c", (T, N))):
            size = int(np.prod(shape))
            out[name] = x[o:o + size].reshape(shape)
            o += size
        return out

    def join(self, p, delta, f, r, c) -> np.ndarray:
        return np.concatenate([np.ravel(p), np.ravel(delta), np.ravel(f), np.ravel(r),
                               np.ravel(c)])


@dataclass
class FloatingModel:
    """Constants of one floating problem."""

    shape: Shape
    mass: float
    inertia: np.ndarray  # object frame
    gravity: np.ndarray  # world
    dt: float
    q_ref: np.ndarray  # (T, 4) reference orientations
    n_hand: int
    n_env: int
    mu: np.ndarray  # (N,) friction per contact
    table_height: float
    goal_frames: np.ndarray  # (K,) frame indices with a pose goal
    goal_pos: np.ndarray  # (K, 3)
    goal_quat: np.ndarray  # (K, 4)
    rot_scale: float  # m per rad in the task residual
    ce_frames: np.ndarray  # (M,)
    ce_point: np.ndarray  # (3,) object frame
    ce_target: np.ndarray  # (M, 3)
    alpha: float  # friction-cone sharpening (1/N)
    eta: float  # c regulariser inside square roots
    eps_f: float  # smoothing of the tangential force norm (N)
    force_scale: float = 1.0  # typical force of the task (N)

    @property
    def T(self) -> int:
        return len(self.q_ref)

    @property
    def N(self) -> int:
        return self.n_hand + self.n_env

    @property
    def layout(self) -> Layout:
        return Layout(self.T, self.N)

    @property
    def is_env(self) -> np.ndarray:
        return np.arange(self.N) >= self.n_hand


class FloatingState:
    """Everything the terms share, computed once per evaluation of x."""

    def __init__(self, model: FloatingModel, x: np.ndarray) -> None:
        self.model = model
        self.x = x
        L = model.layout
        v = L.split(x)
        self.p, self.delta, self.f, self.r, self.c = v["p"], v["delta"], v["f"], v["r"], v["c"]
        T = model.T
        self.q = so3.mul(so3.exp(self.delta), model.q_ref)
        self.Rm = so3.to_matrix(self.q)  # (T, 3, 3)
        self.Jl = so3.left_jacobian(self.delta)  # (T, 3, 3)
        RT = np.swapaxes(self.Rm, 1, 2)
        self.Fb = np.einsum("tab,tjb->tja", RT, self.f)  # body-frame forces
        self.Rr = np.einsum("tab,tjb->tja", self.Rm, self.r)  # contact offsets, world
        self.w = self.p[:, None, :] + self.Rr  # contact positions, world
        # half steps phi[k] = log(q_{k-1}^* q_k), k = 1..T-1; ghosts phi[0] = phi[T] = 0
        self.phi = np.zeros((T + 1, 3))
        self.phi_A = np.zeros((T + 1, 3, 3))  # d phi[k] / d delta_k
        self.phi_B = np.zeros((T + 1, 3, 3))  # d phi[k] / d delta_{k-1}
        if T > 1:
            rel = so3.mul(so3.conj(self.q[:-1]), self.q[1:])
            phi = so3.log(rel)
            Jinv = so3.left_jacobian_inv(phi)
            M = Jinv @ RT[:-1]
            self.phi[1:T] = phi
            self.phi_A[1:T] = M @ self.Jl[1:]
            self.phi_B[1:T] = -M @ self.Jl[:-1]
        dt = model.dt
        I = model.inertia
        self.omega = (self.phi[1:] + self.phi[:-1]) / (2 * dt)  # (T, 3) body
        self.omega_dot = (self.phi[1:] - self.phi[:-1]) / dt**2
        Iw = self.omega @ I.T
        self.Ldot = self.omega_dot @ I.T + np.cross(self.omega, Iw)
        # dLdot/domega = [w]x I - [I w]x
        self.dLdot_domega = so3.skew(self.omega) @ I - so3.skew(Iw)
        # accelerations with the object at rest outside the horizon
        pad = np.vstack([self.p[:1], self.p, self.p[-1:]])
        self.acc = (pad[2:] - 2 * pad[1:-1] + pad[:-2]) / dt**2
        # contact geometry in the object frame
        self.closest, self.n_b, self.sd, self.dn_b = model.shape.surface(self.r)
        self.sqc = np.sqrt(np.maximum(self.c, 0.0) + model.eta)

    # ------------------------------------------------------------ derivative helpers
    def accel_coeffs(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """(frame index of p, coefficient) pairs of acc_t, ghosts folded in: three lists
        indexed like t, giving the column frame and coefficient / dt^2."""
        T = self.model.T
        t = np.arange(T)
        out = []
        for off, coef in ((-1, 1.0), (0, -2.0), (1, 1.0)):
            out.append((np.clip(t + off, 0, T - 1), np.full(T, coef) / self.model.dt**2))
        return out

    def add_Ldot_jac(self, tb: TripletBuilder, rows: np.ndarray, scale: np.ndarray | float
                     ) -> None:
        """Jacobian of scale * Ldot_t (rows[t] .. +3) with respect to the orientations."""
        m = self.model
        L = m.layout
        T = m.T
        dt = m.dt
        I = m.inertia
        scale = np.broadcast_to(np.asarray(scale, dtype=float), (T,))
        # d Ldot_t / d phi[t+1] and d phi[t]
        d_next = I / dt**2 + self.dLdot_domega / (2 * dt)
        d_prev = -I / dt**2 + self.dLdot_domega / (2 * dt)
        t = np.arange(T)
        for dL, k in ((d_next, t + 1), (d_prev, t)):
            ok = (k >= 1) & (k <= T - 1)  # ghosts are constant
            kk = k[ok]
            blocks = scale[ok, None, None] * dL[ok]
            tb.add(rows[ok], L.D(kk), blocks @ self.phi_A[kk])
            tb.add(rows[ok], L.D(kk - 1), blocks @ self.phi_B[kk])

    def world_point_jac(self, tb: TripletBuilder, rows: np.ndarray, t: np.ndarray,
                        j: np.ndarray, scale: np.ndarray, pick: np.ndarray | None = None
                        ) -> None:
        """Jacobian of scale * (pick @ w_tj) (or of w_tj itself) on p, delta, r."""
        L = self.model.layout
        blocks_p = np.broadcast_to(np.eye(3), (len(t), 3, 3))
        blocks_d = -so3.skew(self.Rr[t, j]) @ self.Jl[t]
        blocks_r = self.Rm[t]
        for cols, B in ((L.P(t), blocks_p), (L.D(t), blocks_d), (L.R(t, j), blocks_r)):
            B = scale[:, None, None] * B
            if pick is not None:
                B = pick @ B
            tb.add(rows, cols, B)


# ------------------------------------------------------------------ terms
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
        tau = np.einsum("tj,tja->ta", s.c, np.cross(s.r, s.Fb))
        res = k * (tau - s.Ldot)
        tb = TripletBuilder()
        if jac:
            t, j = _grid(T, N)
            rows = 3 * t
            cj = k * s.c[t, j][:, None, None]
            tb.add(rows, L.C(t, j), k * np.cross(s.r[t, j], s.Fb[t, j]))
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


TERMS = {cls.name: cls for cls in (Task, CeTracking, LinMomentum, AngMomentum, ForceReg,
                                    FrictionCone, CiObject, CiEnvironment, FloatingContactAccel,
                                    AccelerationRegularization,
                                    AngularAccelerationRegularization)}
#: the physics terms whose weight the continuation schedule raises
PHYSICS = ("linMomentum", "angMomentum", "frictionCone")

