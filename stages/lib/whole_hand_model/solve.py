"""Building, initialising, solving and checking the whole-hand problem."""
from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from stages.lib.floating_model.bars import JOINT_STEP_MAX_DEG
from stages.lib.floating_model.build import bounds as floating_bounds
from stages.lib.floating_model.build import variable_scale as floating_scale
from stages.lib.floating_model.problem import FloatingModel, FloatingState
from stages.lib.floating_model.terms import TERMS as FLOATING_TERMS
from stages.lib.geometry import so3
from stages.lib.hands import collision as col
from stages.lib.hands import rolling
from stages.lib.hands.analysis import REACH_TOL, ik_batch, track_ik
from stages.lib.hands.kinematics import finger_fk
from stages.lib.hands.morphology import Finger
from stages.lib.optimisation.cost import CostSum, check_weights
from stages.lib.optimisation.solver import SolveResult, levenberg_marquardt
from stages.lib.whole_hand_model.collision_term import Collision, FixedBody
from stages.lib.whole_hand_model.problem import WholeHandModel, WholeHandState
from stages.lib.whole_hand_model.terms import HAND_TERMS, floating_terms

#: the least x-component (of the tip radius, before normalising) of a starting contact point
#: on the fingertip
FRONT_START = 0.3
#: a keyframe pose whose contact is within this of the tip's axis starts a contact span as
#: it is
FRONT_ANGLE_START_DEG = 75.0
#: a finger without redundancy for its tip centre (three joints or fewer) keeps its keyframe
#: pose up to this angle, its contact then put onto the front (FRONT_START): any other pose
#: reaching the same centre is another IK branch (a flipped elbow), which synthesis never
#: checked between keyframes and which can carry a link through a neighbouring finger; a
#: contact a few degrees behind the equator (synthesis holds the front softly) is the
#: cheaper fault. A redundant finger turns its tip within its self-motion instead, in the
#: first start; the second start (``keep_branch``) keeps every finger's keyframe pose up to
#: this angle, since the other point of its self-motion was never checked against the object
#: and the other fingers either.
FRONT_ANGLE_KEEP_DEG = 100.0
#: a rolled start is used where the rolling equations hold to this (m/s), and its joints
#: turn at most this fraction of their limit in a frame
ROLL_RESIDUAL_MAX = 1e-4
ROLL_STEP_MAX = 0.5
#: the tracked start turns a joint by at most this fraction of its limit per frame
TRACK_STEP_MAX = 0.5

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


def make_cost(model: WholeHandModel, weights: Mapping[str, float], substeps: int = 0
              ) -> CostSum:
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
    cost.add(Collision(col.object_geometry(fm.shape), fm.shape.bounding_radius(), substeps),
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


def frontal_start(f: Finger, centre: np.ndarray, normal: np.ndarray, q_key: np.ndarray,
                  rng: np.random.Generator, starts: int = 32, keep_branch: bool = False
                  ) -> np.ndarray:
    """A pose putting the fingertip centre on ``centre`` (palm frame) with the contact, on the
    side ``-normal`` of the tip, on the tip's front hemisphere: the keyframe pose q_key where
    it already is (within FRONT_ANGLE_START_DEG of the tip's axis, FRONT_ANGLE_KEEP_DEG for a
    finger of three joints or fewer, or for any with ``keep_branch``), else of the IK solutions
    from random starts that reach, the one whose contact is nearest the tip's axis."""
    cand = np.vstack([q_key, f.q_min + (f.q_max - f.q_min) * rng.uniform(size=(starts, f.dof))])
    q, err = ik_batch(f, centre, cand)
    st = finger_fk(f, q)
    # the contact direction in the last link's frame is -R_tip^T n; its angle from +x
    cos = -np.einsum("ba,b->a", st.R_tip[:, :, 0].T, normal)
    angle = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    reached = err <= REACH_TOL
    keep = FRONT_ANGLE_START_DEG if f.dof > 3 and not keep_branch else FRONT_ANGLE_KEEP_DEG
    if reached[0] and angle[0] <= keep or not reached.any():
        return q[0]
    pick = np.flatnonzero(reached)
    return q[pick[np.argmin(angle[pick])]]


def initial_q(model: WholeHandModel, xf: np.ndarray, key_frames: np.ndarray,
              key_q: np.ndarray, seed: int, keep_branch: bool = False
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The floating variables, joint trajectories and fingertip contact points to start from
    (xf, q, u). A finger in contact starts each contact span from a frontal pose
    (``frontal_start``) and follows its contact by IK frame after frame, each frame
    warm-started from the one before moved as the hand's keyframe poses (interpolated in
    time) move, no coordinate turning more than half its limit per frame; so the IK branch is
    continuous and a finger never flips through the object. Where pure rolling integrates
    along a span (``roll_span``), the span rolls instead, its contacts on the object in xf
    with it. Between its contact spans a lifted finger moves linearly in joint space from
    where one span ends to where the next begins (before the first and after the last it
    holds still); a finger never in contact keeps the keyframe poses, interpolated in
    time. ``keep_branch``: every finger, redundant or not, starts its spans from its keyframe
    pose where the contact is at most FRONT_ANGLE_KEEP_DEG behind the tip's axis."""
    rng = np.random.default_rng(seed)
    hand = model.hand
    T = model.T
    slices = hand.q_slices()
    frames = np.arange(T)
    q = np.stack([np.interp(frames, key_frames, key_q[:, a]) for a in range(hand.nq)],
                 axis=1) if len(key_frames) > 1 else np.repeat(key_q[:1], T, axis=0)
    q = q.astype(float)
    targets = contact_targets(model, xf)
    fs0 = FloatingState(model.floating, xf)
    normals = np.einsum("tab,tjb->tja", fs0.Rm, fs0.n_b)[:, :model.Nh] @ model.base_R
    for j, i in enumerate(model.finger_of_contact):
        f, s = hand.fingers[int(i)], slices[int(i)]
        act = np.flatnonzero(model.c[:, j] > 0.5)
        if not len(act):
            continue
        for t0 in act[np.r_[True, np.diff(act) > 1]]:  # where each contact span begins
            q[t0, s] = frontal_start(f, targets[t0, j], normals[t0, j], q[t0, s], rng,
                                     keep_branch=keep_branch)
        travel = TRACK_STEP_MAX * min(float(f.v_max.min()) * model.floating.dt,
                                      np.radians(JOINT_STEP_MAX_DEG))
        q[act, s] = track_ik(f, targets[act, j], rng, q_start=q[act[0], s], guide=q[act, s],
                             restarts=0, max_travel=travel)
    u = np.zeros((T, model.Nh, 3))
    r = fs0.r.copy()
    for j, i in enumerate(model.finger_of_contact):
        f, s = hand.fingers[int(i)], slices[int(i)]
        st = finger_fk(f, q[:, s])
        w_palm = (fs0.w[:, j] - model.base_p) @ model.base_R
        d = np.einsum("tba,tb->ta", st.R_tip, w_palm - st.tip)
        d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
        u[:, j] = f.tip_radius * d
        act = np.flatnonzero(model.c[:, j] > 0.5)
        for span in np.split(act, np.flatnonzero(np.diff(act) > 1) + 1) if len(act) else []:
            if len(span) > 1:
                roll_span(model, fs0, j, f, span, q[:, s], u[:, j], r[:, j])
        if f.tip_surface == "hemisphere":  # onto its front, where a contact may lie
            d = u[:, j] / f.tip_radius
            d[:, 0] = np.maximum(d[:, 0], FRONT_START)
            u[:, j] = f.tip_radius * d / np.linalg.norm(d, axis=1, keepdims=True)
        for a in range(f.dof):
            if len(act):
                q[:, s.start + a] = np.interp(frames, act, q[act, s.start + a])
    v = model.floating.layout.split(xf)
    xf = model.floating.layout.join(v["p"], v["delta"], v["f"], r, v["c"])
    return xf, q, u


def roll_span(model: WholeHandModel, fs: FloatingState, j: int, f: Finger, span: np.ndarray,
              q: np.ndarray, u: np.ndarray, r: np.ndarray) -> bool:
    """Replace one contact span of the start by pure rolling (Härtl's rolling kinematics,
    stages.lib.hands.rolling) from its first frame along the object's path, where the rolled
    finger keeps its joint limits and its equations hold (a finger with fewer than three
    joints cannot roll along an arbitrary path); q (T, dof), u (T, 3) and r (T, 3) are
    updated in place. Whether the span was replaced."""
    Rb, bp = model.base_R, model.base_p
    qb = so3.from_matrix(Rb)
    p = (fs.p[span] - bp) @ Rb
    quat = so3.mul(so3.conj(qb)[None], fs.q[span])
    # near a singular pose the rolling rates blow up: a start that turns a joint faster than
    # its drive can is no start
    step_max = ROLL_STEP_MAX * min(float(f.v_max.min()) * model.floating.dt,
                                   np.radians(JOINT_STEP_MAX_DEG))

    def fails(q_a: np.ndarray, q_b: np.ndarray, residual: float) -> bool:
        return bool(np.any(q_b < f.q_min - 1e-9) or np.any(q_b > f.q_max + 1e-9)
                    or np.abs(q_b - q_a).max() > step_max or residual > ROLL_RESIDUAL_MAX)

    rolled = rolling.integrate(f, model.floating.shape, q[span[0]], u[span[0]], r[span[0]],
                               model.floating.dt * span, p, quat, stop=fails)
    if len(rolled.q) < len(span) or fails(rolled.q[-2], rolled.q[-1], rolled.residual[-1]):
        return False
    q[span], u[span], r[span] = rolled.q, rolled.u, rolled.r
    return True


def bounds(model: WholeHandModel) -> tuple[np.ndarray, np.ndarray]:
    """The floating bounds with every contact invariant held at the plan's value, and the
    joint ranges."""
    fm = model.floating
    lo_f, hi_f = floating_bounds(fm)
    L = fm.layout
    t, j = np.meshgrid(np.arange(fm.T), np.arange(fm.N), indexing="ij")
    ci = L.C(t.ravel(), j.ravel())
    lo_f[ci] = hi_f[ci] = model.c.ravel()
    # the joints' stops are hard: a drive cannot push through them, however the other terms
    # pull (the jointLimits term keeps the plan off them by its knot)
    n_u = model.n - model.n_floating - model.T * model.nq
    hand = model.hand
    return (np.concatenate([lo_f, np.tile(hand.q_min, model.T), np.full(n_u, -np.inf)]),
            np.concatenate([hi_f, np.tile(hand.q_max, model.T), np.full(n_u, np.inf)]))


def variable_scale(model: WholeHandModel) -> np.ndarray:
    r_tip = min(f.tip_radius for f in model.hand.fingers)
    return np.concatenate([floating_scale(model.floating),
                           np.full(model.T * model.nq, 0.5),
                           np.full(3 * model.T * model.Nh, r_tip)])


def solve(model: WholeHandModel, x0: np.ndarray, params: Mapping[str, Any],
          iterations: int, progress=None) -> SolveResult:
    cost = make_cost(model, params["weights"], int(params["substeps"]))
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


def torque_map(s: WholeHandState) -> np.ndarray:
    """(T, nq, 3N) G with tau = G vec(f): the joint torques that balance the forces f (N, 3;
    world, on the object) at the fingertips' contact points (as hand_checks sums them);
    zero columns for table contacts."""
    model = s.model
    G = np.zeros((model.T, model.hand.nq, 3 * model.floating.N))
    slices = model.hand.q_slices()
    for j, ck in enumerate(s.contacts):
        # tau_k += J_palm^T (R_b^T f)
        G[:, slices[ck.finger], 3 * j:3 * j + 3] += np.einsum(
            "taj,ba->tjb", ck.J_palm, model.base_R)
    return G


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
