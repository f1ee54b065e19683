"""Floating post-processing (000, "Floating Post-Processing"), in its strong form.

1. Snap the contact invariants: c > 0.5 becomes 1, the rest 0; lifted contacts carry no force.
   Where a frame cannot be balanced with the snapped set, contacts the optimiser still used
   (c above ``c_keep``) are put back and the frame is solved again; failing that, every
   contact whose point lies within ``SURFACE_TOL`` of the surface.
2. Put active contact points on the surface (their projection; ci_object has them within a
   fraction of a millimetre already), keeping the normal the optimiser used at edges.
3. With the motion and the contact points fixed, the forces of each frame are a convex
   problem: the Newton-Euler equalities, a second-order friction cone per active contact, and
   the forces nearest to the optimised ones. A table contact whose material point moves
   (faster than ``SLIDE_SPEED``: the object's point at the contact, from the frame before to
   this one) slides, so its friction is kinetic: on the cone's edge and opposing the slide,
   a linear equality (f_t = -mu f_n v/|v|); the table can then only resist the motion.
   A per-frame conic programme (cvxpy, Clarabel) makes the plan exactly balanced where that is feasible; an exact L1 penalty on the
   equality residual keeps every frame solvable and names the frames where it is not.

The programme is built once with parameters (DPP), so each frame only re-solves.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from stages.lib.floating_model.bars import SURFACE_TOL  # contacts the force solve may use
from stages.lib.floating_model.problem import (FloatingModel, FloatingState, required_wrench,
                                    table_slip_velocity)
from stages.lib.floating_model.validity import exact_force_bound, exact_torque_bound
from stages.lib.geometry import so3

#: how far outside the surface a snapped contact point is put, along its own normal (m)
SNAP_OFFSET = 1e-9
#: a frame that cannot keep its friction margin widens its cones to the full one in this
#: many steps, keeping the narrowest that balances it
MARGIN_STEPS = 4
#: weight of the L1 penalty on the Newton-Euler residual (exact once above the multipliers)
PENALTY = 1e4
#: a table contact whose material point moves faster than this slides (m/s): far above the
#: rounding of a point the commanded path holds still (1e-16 m/s), and slow enough that
#: static friction below it does no measurable work (under 1e-9 W for a newton)
SLIDE_SPEED = 1e-9


@dataclass
class PostResult:
    x: np.ndarray
    infeasible_frames: list[int]
    residual_force: np.ndarray  # (T,) norm of the force residual the conic solve left
    residual_torque: np.ndarray  # (T,)
    solver_status: list[str]
    #: frames whose hand contacts could not be kept within the friction margin, or pressing
    #: with the least normal force
    margin_short_frames: list[int] = field(default_factory=list)


class FrameForces:
    """The per-frame conic programme for N contacts, as a parametrised cvxpy problem."""

    def __init__(self, N: int, mu: np.ndarray, force_scale: float, length: float,
                 second_cone: bool = False, margin: bool = False, n_joints: int = 0) -> None:
        """Torques enter divided by ``length`` (the object's size), so that the slack of the
        force and torque rows is in newtons alike. ``second_cone`` adds a second friction
        cone per contact about another axis (a fingertip's normal beside the object's).
        ``margin`` adds, per contact, a narrower cone of the given fraction of mu (the grip
        to spare a plan keeps), set per solve; with ``n_joints``, the joint torques that
        balance the forces (a torque map G, tau = G vec(f)) within the drives' limits."""
        import cvxpy as cp

        self.N = N
        self.mu = np.asarray(mu, dtype=float)
        self.length = float(length)
        self.f = cp.Variable((N, 3))
        self.s = cp.Variable(6)
        self.active = cp.Parameter(N, nonneg=True)
        self.axis = [cp.Parameter(3) for _ in range(N)]
        self.tangent = [cp.Parameter((2, 3)) for _ in range(N)]
        self.arm = [cp.Parameter((3, 3)) for _ in range(N)]  # skew(R r_j)
        self.f_ref = cp.Parameter((N, 3))
        # kinetic friction of a sliding contact, K f = 0 (zero for every other contact)
        self.kinetic = [cp.Parameter((2, 3)) for _ in range(N)]
        self.wrench = cp.Parameter(6)
        cons = []
        big = 1e4
        self.axis2 = [cp.Parameter(3) for _ in range(N)] if second_cone else []
        self.tangent2 = [cp.Parameter((2, 3)) for _ in range(N)] if second_cone else []
        # a sliding contact's cone is relaxed (by ``big``): its kinetic equality puts the
        # force on the cone's edge already, and an interior-point method meets a cone it must
        # touch exactly only inaccurately
        self.sliding = cp.Parameter(N, nonneg=True)
        for j in range(N):
            fj = self.f[j]
            cons.append(cp.norm(self.tangent[j] @ fj)
                        <= float(mu[j]) * (self.axis[j] @ fj) + big * self.sliding[j])
            cons.append(self.axis[j] @ fj >= 0)
            if second_cone:
                cons.append(cp.norm(self.tangent2[j] @ fj)
                            <= float(mu[j]) * (self.axis2[j] @ fj) + big * self.sliding[j])
            cons.append(cp.norm(fj, "inf") <= big * self.active[j])
            cons.append(self.kinetic[j] @ fj == 0)
        # the narrower cones: fraction * mu * axis as one parameter each (DPP)
        self.narrow = [cp.Parameter(3) for _ in range(N)] if margin else []
        self.narrow2 = [cp.Parameter(3) for _ in range(N)] if margin and second_cone else []
        # and a least normal force per contact (force-scale units; 0 where none)
        self.floor = cp.Parameter(N, nonneg=True) if margin else None
        self.torque_map = cp.Parameter((n_joints, 3 * N)) if margin and n_joints else None
        self.tau_max = cp.Parameter(n_joints, nonneg=True) if self.torque_map is not None \
            else None
        if self.torque_map is not None:
            cons.append(cp.abs(self.torque_map @ cp.vec(self.f, order="C")) <= self.tau_max)
        for j in range(N if margin else 0):
            fj = self.f[j]
            cons.append(self.axis[j] @ fj >= self.floor[j])
            cons.append(cp.norm(self.tangent[j] @ fj) <= self.narrow[j] @ fj
                        + big * self.sliding[j])
            if second_cone:
                cons.append(cp.norm(self.tangent2[j] @ fj) <= self.narrow2[j] @ fj
                            + big * self.sliding[j])
        total = cp.sum(self.f, axis=0)
        moment = sum(self.arm[j] @ self.f[j] for j in range(N))
        cons.append(cp.hstack([total, moment / length]) + self.s == self.wrench)
        # the variables are forces in units of the task's force scale (a 5 g pencil and a
        # 100 g ball give the solver the same numbers); solve() converts in and out
        self.force_scale = float(force_scale)
        obj = cp.sum_squares(self.f - self.f_ref) + PENALTY * cp.norm1(self.s)
        self.problem = cp.Problem(cp.Minimize(obj), cons)

    def solve(self, active, axis, tangent, arm, f_ref, wrench, axis2=None, tangent2=None,
              kinetic=None, fraction=None, floor=None, torque_map=None, tau_max=None):
        """``fraction`` (N,): each contact's narrower cone, as a fraction of its mu, and
        ``floor`` (N,) its least normal force (N) (with ``margin`` only; 1 and 0 leave a
        contact its full cone and no floor)."""
        import cvxpy as cp

        if self.narrow:
            frac = np.ones(self.N) if fraction is None else np.asarray(fraction, float)
            least = np.zeros(self.N) if floor is None else np.asarray(floor, float)
            self.floor.value = np.where(active, least, 0.0) / self.force_scale
            if self.torque_map is not None:
                self.torque_map.value = torque_map
                self.tau_max.value = np.asarray(tau_max, float) / self.force_scale
            for j in range(self.N):
                self.narrow[j].value = frac[j] * self.mu[j] * axis[j]
                if self.narrow2:
                    self.narrow2[j].value = frac[j] * self.mu[j] * axis2[j]

        self.active.value = active.astype(float)
        slides = (np.zeros(self.N, dtype=bool) if kinetic is None
                  else np.abs(kinetic).reshape(self.N, -1).max(axis=1) > 0)
        self.sliding.value = slides.astype(float)
        for j in range(self.N):
            self.kinetic[j].value = (np.zeros((2, 3)) if kinetic is None
                                     else kinetic[j] * float(active[j]))
            self.axis[j].value = axis[j]
            self.tangent[j].value = tangent[j]
            self.arm[j].value = arm[j]
            if self.axis2:
                self.axis2[j].value = axis2[j]
                self.tangent2[j].value = tangent2[j]
        fs = self.force_scale
        self.f_ref.value = f_ref / fs
        self.wrench.value = np.concatenate([wrench[:3], wrench[3:] / self.length]) / fs
        try:
            with warnings.catch_warnings():
                # "solution may be inaccurate" is recorded in the frame's status; the
                # balance residual it leaves is checked against the bound either way
                warnings.simplefilter("ignore", UserWarning)
                self.problem.solve(solver=cp.CLARABEL)
        except cp.error.SolverError:
            return None, np.full(6, np.inf), "solver_error"
        if self.f.value is None:
            return None, np.full(6, np.inf), str(self.problem.status)
        f = np.where(active[:, None], self.f.value * fs, 0.0)
        if kinetic is not None:
            # a sliding contact's force exactly on its kinetic direction (the equality holds
            # only to the solver's tolerance, large beside a pencil's light touch): with
            # K = T + mu d a^T, K a = mu d, so f = f_n (a - T^T K a)
            for j in np.flatnonzero(slides & active):
                a, Tj, K = axis[j], tangent[j], kinetic[j]
                f[j] = float(a @ f[j]) * (a - Tj.T @ (K @ a))
        slack = self.s.value.copy() * fs
        slack[3:] *= self.length
        return f, slack, str(self.problem.status)


def sliding_table(model: FloatingModel, state: FloatingState) -> tuple[np.ndarray, np.ndarray]:
    """(T, N) whether each table contact slides, and (T, N, 3) the tangential velocity of the
    object's material point at it (world): from the frame before (the one after, at the
    first frame)."""
    T, N = model.T, model.N
    v = np.zeros((T, N, 3))
    if T > 1 and model.n_env:
        v[1:] = table_slip_velocity(model, state)
        nxt = state.p[1, None, :] + np.einsum("ab,jb->ja", state.Rm[1], state.r[0])
        v[0] = (nxt - state.w[0]) / model.dt
        v[0, :, 2] = 0.0  # the table's normal is +z
    slides = model.is_env[None, :] & (np.linalg.norm(v, axis=-1) > SLIDE_SPEED)
    return slides, v


def kinetic_rows(model: FloatingModel, tangent: np.ndarray, axis: np.ndarray,
                 slides: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(T, N, 2, 3) K with K f = 0 iff f_t = -mu f_n v/|v| (tangent coordinates), for the
    sliding contacts; zero rows for the others."""
    vhat = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-300)
    d2 = np.einsum("tjka,tja->tjk", tangent, vhat)
    K = tangent + model.mu[None, :, None, None] * d2[..., :, None] * axis[..., None, :]
    return np.where(slides[..., None, None], K, 0.0)


def postprocess(model: FloatingModel, x: np.ndarray, tol_force: float, tol_torque: float,
                c_keep: float = 0.05, fallback: bool = True,
                second_axes: np.ndarray | None = None,
                friction_margin: float | np.ndarray = 1.0,
                normal_min: float = 0.0, torque_map: np.ndarray | None = None,
                tau_max: np.ndarray | None = None) -> PostResult:
    """``fallback`` false keeps the snapped contact set in every frame (the whole-hand stage,
    whose lifted fingers are not at their plan points); ``second_axes`` (T, N, 3) are the
    axes of a second friction cone each force must also lie in (the fingertips' normals).
    ``friction_margin`` below 1 (a number, or (T, N) per contact and frame): the hand
    contacts' forces are kept within that fraction of their cones where the frame can be
    balanced so; the frames where it cannot keep the full cones and are named in
    ``margin_short_frames``. With the margin, every active hand contact presses with at
    least ``normal_min`` (N) too, and, given ``torque_map`` (T, nq, 3N: the joint torques of
    the forces on the object) and ``tau_max`` (nq,), the drives stay within their limits."""
    L = model.layout
    v = {k: a.copy() for k, a in L.split(x).items()}
    c = (v["c"] > 0.5).astype(float)
    closest, normal, sd = model.shape.project(v["r"])
    # A point on an edge or rim has a cone of normals, and the exact edge point takes one
    # face's by tie-break (up to 90 degrees from the one the optimiser used, and from the
    # fingertip's). A nanometre outside along the optimised point's own normal keeps that
    # normal; on a smooth face it changes nothing but the nanometre.
    closest = closest + SNAP_OFFSET * normal
    # a table contact can only be used where its point, once on the surface, is on the table
    s0 = FloatingState(model, L.join(v["p"], v["delta"], v["f"], closest, v["c"]))
    on_table = ~model.is_env[None, :] | (np.abs(s0.w[..., 2] - model.table_height)
                                         <= SURFACE_TOL)
    c *= on_table  # a table contact off the table cannot push: it is lifted
    used = (v["c"] > c_keep) & on_table
    near = (np.abs(sd) <= SURFACE_TOL) & on_table
    r = np.where((used | near)[..., None], closest, v["r"])
    f_opt = v["f"] * v["c"][..., None]
    x1 = L.join(v["p"], v["delta"], f_opt, r, c)
    state = FloatingState(model, x1)
    force, torque = required_wrench(model, state)
    axis = np.where(model.is_env[None, :, None], np.array([0.0, 0.0, 1.0]),
                    -np.einsum("tab,tjb->tja", state.Rm, state.n_b))
    tangent = so3.tangent_basis(axis)
    arms = so3.skew(state.Rr)
    fscale = model.force_scale
    prog = FrameForces(model.N, model.mu, fscale, model.shape.bounding_radius(),
                       second_cone=second_axes is not None)
    # the table's friction is the table's: a sliding contact's is kinetic, on its edge
    fraction = np.where(model.is_env[None, :], 1.0,
                        np.broadcast_to(np.asarray(friction_margin, float), (model.T, model.N)))
    floor = np.where(model.is_env, 0.0, float(normal_min))
    exact_f, exact_t = exact_force_bound(model), exact_torque_bound(model)
    narrow = None
    if (fraction < 1.0).any():
        narrow = FrameForces(model.N, model.mu, fscale, model.shape.bounding_radius(),
                             second_cone=second_axes is not None, margin=True,
                             n_joints=0 if torque_map is None else torque_map.shape[1])
    margin_short: list[int] = []
    tangent2 = so3.tangent_basis(second_axes) if second_axes is not None else None
    slides, v_slide = sliding_table(model, state)
    kinetic = kinetic_rows(model, tangent, axis, slides, v_slide)
    f_new = np.zeros_like(f_opt)
    res_f = np.zeros(model.T)
    res_t = np.zeros(model.T)
    statuses = []
    infeasible = []
    for t in range(model.T):
        wrench = np.concatenate([force[t], torque[t]])
        tries = [c[t] > 0]
        for more in (used[t] | tries[0], near[t] | used[t] | tries[0]) if fallback else ():
            if (more & ~tries[-1]).any():
                tries.append(more)
        best = None
        seconds = ((second_axes[t], tangent2[t]) if second_axes is not None else (None, None))
        kept = False
        with_margin = narrow is not None and bool((fraction[t] < 1.0).any())
        # the margin with the normal floor; failing that, the margin alone (a frame with two
        # fingers on the object may have no squeeze that lifts both to the floor), then
        # cones widened in steps towards the full one: as much grip as the frame allows
        none = np.zeros_like(floor)
        ladder = [(fraction[t], floor)] if floor.any() else []
        ladder += [(fraction[t] + k / MARGIN_STEPS * (1.0 - fraction[t]), none)
                   for k in range(MARGIN_STEPS)]
        for step, (frac, least) in enumerate(ladder if with_margin else []):
            f, sl, status = narrow.solve(tries[0], axis[t], tangent[t], arms[t], f_opt[t],
                                         wrench, *seconds, kinetic=kinetic[t],
                                         fraction=frac, floor=least,
                                         torque_map=None if torque_map is None
                                         else torque_map[t], tau_max=tau_max)
            # a grip to spare balances the frame exactly (DESIGN 11's bound), or is not had
            if f is not None and (np.linalg.norm(sl[:3]) <= exact_f
                                  and np.linalg.norm(sl[3:]) <= exact_t):
                statuses.append(status)
                f_new[t] = f
                res_f[t], res_t[t] = np.linalg.norm(sl[:3]), np.linalg.norm(sl[3:])
                kept = True
                if step > 0:  # short of the floor, or of the margin
                    margin_short.append(t)
                break
        if kept:
            continue
        if with_margin:
            margin_short.append(t)
        for active in tries:
            f, sl, status = prog.solve(active, axis[t], tangent[t], arms[t], f_opt[t], wrench,
                                       *seconds, kinetic=kinetic[t])
            if f is None:
                continue
            rf, rt = float(np.linalg.norm(sl[:3])), float(np.linalg.norm(sl[3:]))
            ok = rf <= tol_force and rt <= tol_torque
            if best is None or ok or (rf / tol_force + rt / tol_torque
                                      < best[3] / tol_force + best[4] / tol_torque):
                best = (active, f, status, rf, rt)
            if ok:
                break
        if best is None:
            statuses.append("failed")
            infeasible.append(t)
            f_new[t] = 0.0
            res_f[t] = res_t[t] = np.inf
            continue
        active, f, status, res_f[t], res_t[t] = best
        statuses.append(status)
        c[t] = active.astype(float)
        f_new[t] = f
        if res_f[t] > tol_force or res_t[t] > tol_torque:
            infeasible.append(t)
    r = np.where((c > 0)[..., None], closest, v["r"])
    x2 = L.join(v["p"], v["delta"], f_new, r, c)
    return PostResult(x2, infeasible, res_f, res_t, statuses, margin_short)
