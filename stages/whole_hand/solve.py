"""Building, initialising, solving and checking the whole-hand problem."""
from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from stages.contact.build import bounds as floating_bounds
from stages.contact.build import variable_scale as floating_scale
from stages.contact.problem import FloatingModel, FloatingState
from stages.contact.terms import TERMS as FLOATING_TERMS
from stages.geometry import so3
from stages.hands import collision as col
from stages.hands.analysis import track_ik
from stages.hands.kinematics import finger_fk
from stages.optim.cost import CostSum, check_weights
from stages.optim.solver import SolveResult, levenberg_marquardt
from stages.whole_hand.collision_term import Collision, FixedBody
from stages.whole_hand.problem import WholeHandModel, WholeHandState
from stages.whole_hand.terms import HAND_TERMS, floating_terms

#: every term of the whole-hand cost: the floating-contact terms, the hand's, the collision term
TERM_NAMES = (*FLOATING_TERMS, *HAND_TERMS, Collision.name)


def plan_vector(fm: FloatingModel, plan: Mapping[str, np.ndarray]) -> np.ndarray:
    """The floating plan as floating variables about its own orientations (delta = 0)."""
    fm.q_ref = so3.continuous(so3.normalize(plan["object_quat"].copy()))
    T = fm.T
    return fm.layout.join(plan["object_pos"], np.zeros((T, 3)), plan["contact_force_world"],
                          plan["contact_pos_local"], plan["contact_c"])


def fixed_bodies(base_R: np.ndarray, base_p: np.ndarray, table: Mapping[str, Any] | None,
                 side: float = 1.0) -> list[FixedBody]:
    """The palm (the half-space behind its plane) and the table, in the palm frame."""
    n_palm = np.array([0.0, 0.0, side])
    out = [FixedBody("palm", col.halfspace(n_palm, 0.0), plane=(n_palm, 0.0))]
    if table is not None:
        # the world solid z <= h is n . x <= h - b_z in the palm frame, n = R_b^T e_z
        n = base_R.T @ np.array([0.0, 0.0, 1.0])
        d = float(table["height"]) - float(base_p[2])
        out.append(FixedBody("table", col.halfspace(n, d), plane=(n, d)))
    return out


def make_cost(model: WholeHandModel, weights: Mapping[str, float]) -> CostSum:
    check_weights(weights, TERM_NAMES)
    cost = CostSum()
    fm = model.floating
    for name, term in floating_terms().items():
        w = float(weights.get(name, 0.0))
        if name == "ceTracking" and len(fm.ce_frames) == 0:
            w = 0.0
        if name == "ci_environment" and fm.n_env == 0:
            w = 0.0
        cost.add(term, w)
    for name, cls in HAND_TERMS.items():
        cost.add(cls(), float(weights.get(name, 0.0)))
    cost.add(Collision(col.object_geometry(fm.shape), fm.shape.bounding_radius()),
             float(weights.get(Collision.name, 0.0)))
    return cost


def contact_targets(model: WholeHandModel, xf: np.ndarray) -> np.ndarray:
    """(T, N_h, 3) fingertip-centre targets in the palm frame: the tip sphere touching the
    object at each plan contact from outside."""
    fs = FloatingState(model.floating, xf)
    n_w = np.einsum("tab,tjb->tja", fs.Rm, fs.n_b)[:, :model.Nh]
    radii = np.array([model.hand.fingers[int(i)].tip_radius for i in model.finger_of_contact])
    centres = fs.w[:, :model.Nh] + radii[None, :, None] * n_w
    return (centres - model.base_p) @ model.base_R


def initial_q(model: WholeHandModel, xf: np.ndarray, key_frames: np.ndarray,
              key_q: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Joint trajectories and fingertip contact points to start from: the hand's keyframe
    poses interpolated in time, and at every frame where a finger is in contact, IK from that
    pose onto its contact (from the previous frame's pose when the hand has one keyframe
    only); lifted fingers keep the interpolated pose (their plan point may be anywhere)."""
    rng = np.random.default_rng(seed)
    hand = model.hand
    T = model.T
    slices = hand.q_slices()
    frames = np.arange(T)
    q = np.stack([np.interp(frames, key_frames, key_q[:, a]) for a in range(hand.nq)],
                 axis=1) if len(key_frames) > 1 else np.repeat(key_q[:1], T, axis=0)
    q = q.astype(float)
    targets = contact_targets(model, xf)
    for j, i in enumerate(model.finger_of_contact):
        f, s = hand.fingers[int(i)], slices[int(i)]
        act = np.flatnonzero(model.c[:, j] > 0.5)
        if not len(act):
            continue
        anchors = ({n: q[t, s] for n, t in enumerate(act)} if len(key_frames) > 1
                   else {0: q[act[0], s]})
        q[act, s] = track_ik(f, targets[act, j], rng, q_start=q[act[0], s], anchors=anchors)
    fs = FloatingState(model.floating, xf)
    u = np.zeros((T, model.Nh, 3))
    for j, i in enumerate(model.finger_of_contact):
        f, s = hand.fingers[int(i)], slices[int(i)]
        st = finger_fk(f, q[:, s])
        w_palm = (fs.w[:, j] - model.base_p) @ model.base_R
        d = np.einsum("tba,tb->ta", st.R_tip, w_palm - st.tip)
        n = np.linalg.norm(d, axis=1, keepdims=True)
        u[:, j] = f.tip_radius * d / np.maximum(n, 1e-12)
    return q, u


def bounds(model: WholeHandModel) -> tuple[np.ndarray, np.ndarray]:
    """The floating bounds with every contact invariant held at the plan's value."""
    fm = model.floating
    lo_f, hi_f = floating_bounds(fm)
    L = fm.layout
    t, j = np.meshgrid(np.arange(fm.T), np.arange(fm.N), indexing="ij")
    ci = L.C(t.ravel(), j.ravel())
    lo_f[ci] = hi_f[ci] = model.c.ravel()
    n_rest = model.n - model.n_floating
    return (np.concatenate([lo_f, np.full(n_rest, -np.inf)]),
            np.concatenate([hi_f, np.full(n_rest, np.inf)]))


def variable_scale(model: WholeHandModel) -> np.ndarray:
    r_tip = min(f.tip_radius for f in model.hand.fingers)
    return np.concatenate([floating_scale(model.floating),
                           np.full(model.T * model.nq, 0.5),
                           np.full(3 * model.T * model.Nh, r_tip)])


def solve(model: WholeHandModel, x0: np.ndarray, params: Mapping[str, Any],
          iterations: int, progress=None) -> SolveResult:
    cost = make_cost(model, params["weights"])
    lo, hi = bounds(model)
    n = model.n

    def evaluate(z: np.ndarray, jac: bool):
        return cost.evaluate(WholeHandState(model, z), n, jac)

    def cb(it, f, costs, step, lam):
        if progress is not None:
            progress("whole hand", it, iterations, f, costs)

    solver = params["solver"]
    return levenberg_marquardt(evaluate, x0, lo, hi, max_iterations=iterations,
                               ftol=float(solver["ftol"]), gtol=float(solver["gtol"]),
                               callback=cb, x_scale=variable_scale(model),
                               max_step=float(solver["max_step"]),
                               curvature_floor=float(solver["curvature_floor"]),
                               ordering="band",
                               stall_window=int(solver.get("stall_window", 0)),
                               stall_tol=float(solver.get("stall_tol", 0.0)))


def tip_axes(model: WholeHandModel, x: np.ndarray) -> np.ndarray:
    """(T, N, 3) each contact's cone axis on the hand's side: the fingertip's outward normal
    at the contact for hand contacts (the force on the object pushes along it), +z for the
    table's."""
    s = WholeHandState(model, x)
    out = np.tile(np.array([0.0, 0.0, 1.0]), (model.T, model.floating.N, 1))
    for j, ck in enumerate(s.contacts):
        out[:, j] = np.einsum("tab,tb->ta", ck.R_tip,
                              ck.u / np.linalg.norm(ck.u, axis=1, keepdims=True))
    return out


def hand_checks(s: WholeHandState) -> dict[str, Any]:
    """The hand's side of the validity of DESIGN 6.3, as numbers."""
    model = s.model
    fs = s.floating
    hand = model.hand
    active = fs.c[:, :model.Nh] > 0.5
    tip_dist = np.zeros((model.T, model.Nh))
    cone = np.zeros((model.T, model.Nh))
    tau = np.zeros((model.T, hand.nq))
    slip_obj = np.zeros(model.Nh)
    slip_tip = np.zeros(model.Nh)
    slices = hand.q_slices()
    for j, ck in enumerate(s.contacts):
        tip_dist[:, j] = np.linalg.norm(ck.p - fs.w[:, j], axis=1)
        f = fs.f[:, j] * fs.c[:, j, None]
        axis = np.einsum("tab,tb->ta", ck.R_tip, ck.u / np.linalg.norm(ck.u, axis=1)[:, None])
        fn = np.einsum("ta,ta->t", f, axis)
        ft = np.linalg.norm(f - fn[:, None] * axis, axis=1)
        mu = float(model.floating.mu[j])
        cone[:, j] = np.where(fn > 1e-12, ft / np.maximum(mu * fn, 1e-300),
                              np.where(ft > 1e-9, np.inf, 0.0))
        tau[:, slices[ck.finger]] += np.einsum("taj,ta->tj", ck.J_palm, f @ model.base_R)
        both = active[1:, j] & active[:-1, j]
        slip_obj[j] = float(np.linalg.norm(np.diff(fs.r[:, j], axis=0), axis=1)[both].sum())
        slip_tip[j] = float(np.linalg.norm(np.diff(ck.u, axis=0), axis=1)[both].sum())
    viol = np.maximum(hand.q_min - s.q, s.q - hand.q_max)
    torque_ratio = np.abs(tau) / hand.tau_max[None, :]
    return {
        "tip_contact_distance_max": float(tip_dist[active].max(initial=0.0)),
        "finger_friction_ratio_max": float(cone[active].max(initial=0.0)),
        "joint_limit_violation": float(max(viol.max(initial=0.0), 0.0)),
        "torque_max": float(np.abs(tau).max(initial=0.0)),
        "torque_ratio_max": float(torque_ratio.max(initial=0.0)),
        "slip_object_total": float(slip_obj.sum()),
        "slip_finger_total": float(slip_tip.sum()),
        "joint_torque": tau,
    }


def max_penetration(s: WholeHandState) -> float:
    """Worst penetration (m) over all frames by coal: finger against finger, the object, the
    palm (links that start on it excluded) and the table."""
    model = s.model
    fs = s.floating
    hand = model.hand
    geom = col.object_geometry(model.floating.shape)
    worst = -np.inf
    eye = col.transform(np.eye(3), np.zeros(3))
    for t in range(model.T):
        bodies = col.hand_bodies(hand, s.q[t])
        T_obj = col.transform(model.base_R.T @ fs.Rm[t],
                              model.base_R.T @ (fs.p[t] - model.base_p))
        for a, A in enumerate(bodies):
            TA = col.transform(A.R, A.p)
            for B in bodies[a + 1:]:
                if B.finger != A.finger:
                    worst = max(worst, col.query(A.geom, TA, B.geom,
                                                 col.transform(B.R, B.p)).penetration)
            worst = max(worst, col.query(A.geom, TA, geom, T_obj).penetration)
            for ob in model.obstacles:
                if ob.name == "palm" and col.starts_on_palm(hand.fingers[A.finger], A.link):
                    continue
                worst = max(worst, col.query(A.geom, TA, ob.geom, eye).penetration)
    return float(worst)
