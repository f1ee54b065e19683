"""Object-pose feedback for the track controller: a corrective wrench on the object from its
pose and velocity error against the plan, shared over the fingertips in contact and applied
through their Jacobians.

Joint-space PD holds the fingers on their planned paths, but nothing pulls the object back
once a contact has slipped: an object that lags its plan by a few degrees lags it to the end.
With the object's pose measured (a camera or a motion-capture marker on a real bench), the
wrench

    W = [K_t e_p + D_t (v_ref - v) + K_t,i int e_p;  K_r e_R + D_r (w_ref - w) + K_r,i int e_R]

(e_p the position error, e_R the rotation vector of R_ref R^T, both in the world) is split
over the fingertips that touch the object, where the plan has them on it, by the grasp map's
least-norm inverse F = G^+ W, with G = [I ... I; [x_1 - p]x ... [x_N - p]x] at the fingertip
centres x_i; moments are scaled by the grasp's size for the inverse, and directions the
fingertips can hardly push (about the line through two of them) are left out rather than
bought with huge forces. Then the corrected forces are kept inside the friction cones: a
finger whose force (as the simulator measures it, plus F_i) would leave its narrowed cone is
pressed towards the finger that opposes it best, an equal and opposite pair on the line
between them (no net wrench), and if that is not enough the whole correction is scaled
down. Each F_i enters as J_i^T F_i. The integral terms take out a steady lag (a table's
friction the plan underestimated); they are clamped so that the integral alone never asks
for more than the wrench limits.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from stages.lib.geometry import so3
from stages.lib.physics.loop import CONTACT_FORCE_MIN, step_grid, step_index


#: singular values of the scaled grasp map below this fraction of the largest are dropped
RCOND = 0.05


@dataclass
class ObjectFeedback:
    t: np.ndarray  # (T,) plan frames
    pos: np.ndarray  # (T, 3) planned object position
    quat: np.ndarray  # (T, 4) planned object orientation (x, y, z, w)
    active: np.ndarray  # (T, n_fingers) bool: the finger touches the object in the plan
    K: np.ndarray  # (6,) stiffness: translation (N/m), rotation (N m/rad)
    D: np.ndarray  # (6,) damping: N s/m, N m s/rad
    Ki: np.ndarray  # (6,) integral gains: N/(m s), N m/(rad s)
    wrench_max: np.ndarray  # (6,) each component of the corrective wrench clipped to this
    mu: float = 0.5  # the narrowed friction coefficient the corrected forces keep within
    period: float = 0.005  # s between two updates (the pose measurement's rate)
    integral: np.ndarray = field(default_factory=lambda: np.zeros(6))
    _t_last: float | None = None
    #: the last corrective wrench (world), for the record
    last_wrench: np.ndarray = field(default_factory=lambda: np.zeros(6))
    _tau: np.ndarray | None = None
    _t_update: float = -np.inf
    _grid: tuple | None = None

    def __post_init__(self) -> None:
        # each plan interval's rotation (world): the slerp in between is exp(s phi_k) q_k
        self._phi = so3.log(so3.mul(self.quat[1:], so3.conj(self.quat[:-1])))
        # anti-windup: the integral alone never asks for more than the limit
        self._cap = np.divide(self.wrench_max, self.Ki, out=np.zeros(6), where=self.Ki > 0)

    @classmethod
    def from_plan(cls, plan: Mapping[str, np.ndarray], scene: Any, params: Mapping[str, Any],
                  mu: float) -> "ObjectFeedback":
        """Gains from ``params``: natural frequency ``omega`` (rad/s) and damping ratio ``xi``
        of the object on its corrective spring, K = m omega^2 and D = 2 xi m omega per axis
        (the object's mass, and its mean principal inertia for rotation), integral time
        ``integral_time`` (s; 0 switches the integral off), the wrench limits ``force_max``
        (N) and ``moment_max`` (N m), ``friction_margin``: the corrected fingertip forces
        stay inside that fraction of the friction cone of ``mu``, and ``period`` (s): how
        often the object's pose is measured and the correction updated."""
        env = np.asarray(plan["contact_is_environment"], bool)
        fingers = np.asarray(plan["finger_of_contact"], int)
        c = np.asarray(plan["contact_c"]) > 0.5
        active = np.zeros((len(plan["t"]), len(scene.hand.fingers)), bool)
        for j in np.flatnonzero(~env):
            active[:, fingers[j]] |= c[:, j]
        ob = scene.object_body
        # one rotational gain for every axis (the world's axes are not the body's principal
        # ones): the mean principal inertia
        m6 = np.concatenate([np.full(3, float(scene.model.body_mass[ob])),
                             np.full(3, float(np.mean(scene.model.body_inertia[ob])))])
        w, xi = float(params["omega"]), float(params["xi"])
        K = m6 * w**2
        D = 2.0 * xi * m6 * w
        Ti = float(params["integral_time"])
        Ki = K / Ti if Ti > 0 else np.zeros(6)
        lim = np.array([float(params["force_max"])] * 3 + [float(params["moment_max"])] * 3)
        return cls(np.asarray(plan["t"], float), np.asarray(plan["object_pos"], float),
                   np.asarray(plan["object_quat"], float), active, K, D, Ki, lim,
                   mu=float(params["friction_margin"]) * float(mu),
                   period=float(params["period"]))

    def reference(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
        """Planned pose, linear and angular velocity (world) at t, and the frame index."""
        p, q, v, w, k = self.references(np.array([t], float))
        return p[0], q[0], v[0], w[0], int(k[0])

    def references(self, ts: np.ndarray) -> tuple[np.ndarray, ...]:
        """``reference`` at every time of ts (K,), at once."""
        T = len(self.t)
        k = np.clip(np.searchsorted(self.t, ts, side="right") - 1, 0, T - 2)
        dt = self.t[k + 1] - self.t[k]
        s = np.clip((ts - self.t[k]) / dt, 0.0, 1.0)[:, None]
        p = (1 - s) * self.pos[k] + s * self.pos[k + 1]
        q = so3.mul(so3.exp(s * self._phi[k]), self.quat[k])
        moving = ((self.t[0] <= ts) & (ts < self.t[-1]))[:, None]
        v = np.where(moving, (self.pos[k + 1] - self.pos[k]) / dt[:, None], 0.0)
        w = np.where(moving, self._phi[k] / dt[:, None], 0.0)
        return p, q, v, w, np.where(s[:, 0] < 0.5, k, k + 1)

    def _reference_at(self, t: float, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                            np.ndarray, int]:
        # the plan sampled once at every simulation step (updates fall on that grid)
        if self._grid is None or self._grid[0] != dt:
            self._grid = (dt, *self.references(step_grid(self.t[-1], dt)))
        k = step_index(t, dt, len(self._grid[1]))
        if k is not None:
            g = self._grid
            return g[1][k], g[2][k], g[3][k], g[4][k], int(g[5][k])
        return self.reference(t)

    def wrench(self, t: float, p: np.ndarray, quat: np.ndarray, v: np.ndarray,
               w: np.ndarray, dt: float | None = None) -> tuple[np.ndarray, int]:
        """The corrective wrench (6,) on the object (world) at time t for its pose and its
        velocity (world), and the plan frame it refers to; the integral advances. ``dt``: the
        simulation's step, on whose grid the plan is sampled once."""
        p_ref, q_ref, v_ref, w_ref, k = (self.reference(t) if dt is None
                                         else self._reference_at(t, dt))
        e = np.concatenate([p_ref - p, so3.log(so3.mul(q_ref, so3.conj(quat)))])
        de = np.concatenate([v_ref - v, w_ref - w])
        if self._t_last is not None and t > self._t_last:
            self.integral += e * (t - self._t_last)
            self.integral = np.clip(self.integral, -self._cap, self._cap)
        self._t_last = t
        W = self.K * e + self.D * de + self.Ki * self.integral
        self.last_wrench = np.clip(W, -self.wrench_max, self.wrench_max)
        return self.last_wrench, k

    def torques(self, t: float, scene: Any) -> np.ndarray:
        """Coordinate torques (nq,) that apply the corrective wrench through the fingers the
        plan has on the object at t and that touch it; recomputed once per ``period`` (the
        rate of the pose measurement) and held in between."""
        if self._tau is not None and t < self._t_update + self.period - 1e-9:
            return self._tau
        self._t_update = t
        p, quat = scene.object_pose()
        v, w = scene.object_velocity()
        W, k = self.wrench(t, p, quat, v, w, float(scene.model.opt.timestep))
        # only fingers that touch: a corrective force on a finger in the air moves the finger
        f_now, n_now = scene.finger_contacts()
        touching = np.linalg.norm(f_now, axis=1) > CONTACT_FORCE_MIN
        fingers = np.flatnonzero(self.active[k] & touching)
        self._tau = np.zeros(scene.hand.nq)
        if len(fingers) < 2:
            return self._tau
        x, J = scene.tips()
        F = distribute(x[fingers] - p, W)
        # kept inside the narrowed friction cones: a correction that makes a finger slip
        # turns the object the wrong way
        F += pinch(f_now[fingers] + F, x[fingers], n_now[fingers], self.mu,
                   float(self.wrench_max[0]))
        F *= cone_scale(f_now[fingers], F, n_now[fingers], self.mu)
        self._tau = np.einsum("nij,ni->j", J[fingers], F)
        return self._tau


def distribute(r: np.ndarray, W: np.ndarray) -> np.ndarray:
    """Least-norm forces (N, 3) at the points r (N, 3, from the object's origin) whose net
    wrench is W (6,), in units where a moment is a force at the grasp's size; directions the
    points can hardly push (about the line through two of them) are left out rather than
    bought with huge forces."""
    L = max(float(np.linalg.norm(r, axis=1).mean()), 1e-3)
    G = np.concatenate([np.tile(np.eye(3), len(r)),
                        so3.skew(r).transpose(1, 0, 2).reshape(3, -1) / L])
    return (np.linalg.pinv(G, rcond=RCOND) @ np.concatenate([W[:3], W[3:] / L])).reshape(-1, 3)


def pinch(f: np.ndarray, x: np.ndarray, n: np.ndarray, mu: float, limit: float,
          rounds: int = 2) -> np.ndarray:
    """Internal forces (N, 3) that press fingers whose forces f (N, 3) lie outside the cone
    |f_t| <= mu f_n back inside. In each round every such finger i, with what its normal
    force lacks measured at the round's start, is pressed towards the finger j that opposes
    it best, along the line x_i -> x_j: an equal and opposite pair on that line changes no
    wrench on the object. When both fingers of a pair lack, both press, so the pair presses
    harder than the least it needs: margin against the slip the correction is there to
    prevent. Each push is at most ``limit`` (N)."""
    out = np.zeros_like(f)
    N = len(f)
    fn = np.einsum("ij,ij->i", f, n)
    if N < 2 or np.all(np.linalg.norm(f - fn[:, None] * n, axis=1) <= mu * fn):
        return out  # every force inside its cone already
    # u[i, j]: the unit vector from finger i to finger j; along[i, j]: how much of a push
    # towards j is normal at i (never j = i)
    u = x[None] - x[:, None]
    d = np.linalg.norm(u, axis=2)
    np.fill_diagonal(d, np.inf)
    u = u / d[..., None]
    along = np.einsum("ijk,ik->ij", u, n)
    np.fill_diagonal(along, -np.inf)
    j = np.argmax(along, axis=1)
    i = np.arange(N)
    best = along[i, j]
    for _ in range(rounds):
        g = f + out
        gn = np.einsum("ij,ij->i", g, n)
        gt = np.linalg.norm(g - gn[:, None] * n, axis=1)
        lack = gt / mu - gn
        push = (lack > 0) & (best >= 0.3)
        if not push.any():
            break
        lam = np.minimum(lack[push] / best[push], limit)[:, None] * u[i[push], j[push]]
        out[i[push]] += lam
        np.add.at(out, j[push], -lam)
    return out


def cone_scale(f: np.ndarray, F: np.ndarray, n: np.ndarray, mu: float) -> float:
    """The largest a in [0, 1] with every f_i + a F_i inside the cone |f_t| <= mu f_n about
    the inward normal n_i (0 if some f_i is outside already).

    h_i(a) = mu g_n(a) - |g_t(a)| along g = f_i + a F_i is concave, so where h_i(0) >= 0 the
    a that keep force i inside form one interval [0, a_i]; a_i < 1 is where h_i first
    vanishes: a root of |g_t(a)|^2 - mu^2 g_n(a)^2 (a quadratic) with g_n(a) >= 0, the
    larger one in [0, 1] (a root at 0 is a force on the cone's edge that the correction
    then moves inside)."""
    fn, Fn = np.einsum("ij,ij->i", f, n), np.einsum("ij,ij->i", F, n)
    ft, Ft = f - fn[:, None] * n, F - Fn[:, None] * n

    def h(a: float | np.ndarray) -> np.ndarray:
        return mu * (fn + a * Fn) - np.linalg.norm(ft + np.multiply.outer(a, Ft), axis=-1)

    if np.all(h(1.0) >= 0.0):
        return 1.0
    if not np.all(h(0.0) >= 0.0):
        return 0.0
    A = np.einsum("ij,ij->i", Ft, Ft) - mu * mu * Fn * Fn
    B = 2.0 * (np.einsum("ij,ij->i", ft, Ft) - mu * mu * fn * Fn)
    C = np.einsum("ij,ij->i", ft, ft) - mu * mu * fn * fn
    a_max = 1.0
    for k in np.flatnonzero(h(1.0) < 0.0):
        if abs(A[k]) < 1e-12 * max(abs(B[k]), abs(C[k]), 1e-300):
            roots = np.array([-C[k] / B[k]])
        else:
            disc = np.sqrt(max(B[k] * B[k] - 4.0 * A[k] * C[k], 0.0))
            roots = np.array([(-B[k] - disc) / (2.0 * A[k]), (-B[k] + disc) / (2.0 * A[k])])
        roots = roots[(roots >= 0.0) & (roots <= 1.0) & (fn[k] + roots * Fn[k] >= 0.0)]
        # where h_i crosses zero downwards; shrunk by a hair so that rounding never leaves
        # the force outside
        a_k = float(roots.max()) if len(roots) else 0.0
        a_max = min(a_max, a_k * (1.0 - 1e-12))
    return a_max
