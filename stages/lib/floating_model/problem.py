"""The floating-contact model of 000 ("Step 1"): its variables, constants and shared state.

State per frame t: object position p_t (world), orientation q_t = exp(delta_t) q_ref,t (a
local rotation vector about a reference that follows the goal path, so the parameterisation
is regular through any rotation; the reference is re-centred between continuation steps), and
per contact j a force f_tj (world), a position r_tj (object frame) and a contact invariant
c_tj in [0, 1]. Contacts are the hand's (the task's ``contacts``) then the environment's
(``environment_contacts``: points on the table, whose friction cone is the table's).

Velocities come from finite differences with the object at rest before the first and after the
last frame: body angular velocity over a step is phi_t / dt with phi_t = log(q_{t-1}^* q_t),
the same vector in the body frames at both ends of the step. The residual terms on this state
are in :mod:`stages.lib.floating_model.terms`. Used by the floating stage and, on the floating part of
its variables, by the whole-hand stage.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import numpy as np

from stages.lib.geometry import so3
from stages.lib.geometry.shapes import Shape
from stages.lib.optimisation.cost import TripletBuilder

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
    #: the speed that contact speeds are measured in (m/s), and the smoothing of |v| (m/s)
    speed_scale: float = 0.01
    eps_v: float = 1e-4
    #: frames whose pose is held at the goal (the commanded path): a subset of goal_frames
    held_frames: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    #: (N, 3) contact points held at the first frame (object frame): where the task says the
    #: fingers (and the table) first touch the object; empty: free
    initial_contacts: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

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
        self.Ldot = self.omega_dot @ I.T + so3.cross(self.omega, Iw)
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


def table_slip_velocity(model: FloatingModel, state: FloatingState) -> np.ndarray:
    """(T-1, N, 3) the tangential velocity (world, z = 0: the table's normal is +z) of the
    object's material point at each contact over each step: the point r_t of the object,
    from its place at frame t-1 to its place at frame t. A table contact slides by it."""
    here = state.w[1:]
    before = state.p[:-1, None, :] + np.einsum("tab,tjb->tja", state.Rm[:-1], state.r[1:])
    v = (here - before) / model.dt
    v[..., 2] = 0.0
    return v


def required_wrench(model: FloatingModel, state: FloatingState) -> tuple[np.ndarray, np.ndarray]:
    """The net contact force (world) and torque about the centre of mass (world) that the
    motion of ``state`` needs: m (x'' - g) and R (I w' + w x I w)."""
    force = model.mass * (state.acc - model.gravity)
    torque = np.einsum("tab,tb->ta", state.Rm, state.Ldot)
    return force, torque
