"""Whether a whole-hand plan is executable (DESIGN 6.3 and 11), as numbers: joint positions,
speeds and accelerations within the hand's limits, nothing penetrating at the frames or
between them, contacts on the fingertips' front hemispheres, fingertips that roll (or slide
with kinetic friction), forces that the fingers can apply.

Each function takes the solved state and returns figures with the frame where each is worst;
``verdict`` names the first bar a plan misses.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from stages.lib.floating_model.bars import (FINGER_CONE_SLACK, JOINT_STEP_MAX_DEG, KINETIC_ANGLE_MAX_DEG,
                                 KINETIC_RATIO_MIN, LIMIT_TOL, PENETRATION_TOL, SLIDE_STEP,
                                 SUBFRAME_SAMPLES, TIP_TOL)
from stages.lib.geometry import so3
from stages.lib.hands import collision as col
from stages.lib.hands import rolling
from stages.lib.hands.kinematics import finger_fk
from stages.lib.whole_hand_model.collision_term import Samples
from stages.lib.whole_hand_model.problem import WholeHandState


def joint_rates(s: WholeHandState) -> dict[str, Any]:
    """Largest step (deg), speed and acceleration relative to the limits (the hand at rest
    before and after the plan), each with its frame."""
    m = s.model
    dt = m.floating.dt
    q = s.q
    out: dict[str, Any] = {}
    if m.T < 2:
        return {"joint_step_max_deg": 0.0, "joint_step_frame": 0,
                "joint_speed_ratio_max": 0.0, "joint_speed_frame": 0,
                "joint_accel_ratio_max": 0.0, "joint_accel_frame": 0}
    dq = np.abs(np.diff(q, axis=0))
    step = np.degrees(dq.max(axis=1))
    speed = (dq / dt / m.hand.v_max[None, :]).max(axis=1)
    qp = np.vstack([q[:1], q, q[-1:]])
    acc = (np.abs(qp[2:] - 2 * qp[1:-1] + qp[:-2]) / dt**2 / m.hand.a_max[None, :]).max(axis=1)
    for name, v, off in (("joint_step_max_deg", step, 1), ("joint_speed_ratio_max", speed, 1),
                         ("joint_accel_ratio_max", acc, 0)):
        out[name] = float(v.max())
        out[name.replace("_max_deg", "_frame").replace("_ratio_max", "_frame")] = int(
            v.argmax()) + off
    return out


def subframe_penetration(s: WholeHandState, samples: int = SUBFRAME_SAMPLES
                         ) -> dict[str, Any]:
    """Worst penetration (m) by coal at every frame and at ``samples`` points between
    frames (q linear, the object's position linear and its orientation by slerp): finger
    against finger, the object, the palm (links that start on it excluded) and the table;
    with where it is (a fractional frame) and against what."""
    model = s.model
    fs = s.floating
    hand = model.hand
    smp = Samples.between(model.T, samples)
    qs = smp.mix(s.q)
    ps = smp.mix(fs.p)
    quat = so3.slerp(fs.q[smp.a], fs.q[smp.b], smp.s)
    chains = [finger_fk(f, qs[:, sl]) for f, sl in zip(hand.fingers, hand.q_slices())]
    bodies = col.chain_bodies(hand.fingers, chains, slice(None))
    geom = col.object_geometry(model.floating.shape)
    Rb, bp = model.base_R, model.base_p
    eye = col.transform(np.eye(3), np.zeros(3))
    worst, at, what = -np.inf, 0.0, ""
    R_obj = so3.to_matrix(quat)
    order = np.argsort(smp.a + smp.s, kind="stable")
    for k in order:
        T_obj = col.transform(Rb.T @ R_obj[k], Rb.T @ (ps[k] - bp))
        tfs = [col.transform(b.R[k], b.p[k]) for b in bodies]
        for a, A in enumerate(bodies):
            cands = [(col.query(A.geom, tfs[a], geom, T_obj).penetration, "object")]
            for ob in model.obstacles:
                if not (ob.name == "palm"
                        and col.starts_on_palm(hand.fingers[A.finger], A.link)):
                    cands.append((col.query(A.geom, tfs[a], ob.geom, eye).penetration,
                                  ob.name))
            for b in range(a + 1, len(bodies)):
                if bodies[b].finger != A.finger:
                    cands.append((col.query(A.geom, tfs[a], bodies[b].geom,
                                            tfs[b]).penetration, "finger"))
            for v, name in cands:
                if v > worst:
                    worst, at, what = v, float(smp.a[k] + smp.s[k]), name
    return {"penetration_max": float(worst), "penetration_at": at, "penetration_with": what}


def slip_step(s: WholeHandState, j: int) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Hand contact j's slip over each step it is active at both ends: (frames t, the
    object's normal at t, the tangential slip of the object's material point at the contact
    over the fingertip's from t to t + 1), or None when it never is."""
    m, fs = s.model, s.floating
    ck = s.contacts[j]
    act = fs.c[:, j] > 0.5
    t = np.flatnonzero(act[1:] & act[:-1])
    if not len(t):
        return None
    st = s.chains[ck.finger]
    obj = (fs.p[t + 1] + np.einsum("tab,tb->ta", fs.Rm[t + 1], fs.r[t, j])) - fs.w[t, j]
    fin_palm = st.tip[t + 1] + np.einsum("tab,tb->ta", st.R_tip[t + 1], ck.u[t])
    fin = (fin_palm @ m.base_R.T + m.base_p) - ck.p[t]
    n = np.einsum("tab,tb->ta", fs.Rm[t], fs.n_b[t, j])
    slip = obj - fin
    return t, n, slip - np.einsum("ta,ta->t", slip, n)[:, None] * n


def grip(s: WholeHandState) -> dict[str, Any]:
    """How much of its friction cone each active hand contact uses, |f_t| / (mu f_n), at
    its worst over the plan and at the median frame's worst."""
    m, fs = s.model, s.floating
    Nh = m.Nh
    n = np.einsum("tab,tjb->tja", fs.Rm[:, :, :], fs.n_b[:, :Nh])
    f = fs.f[:, :Nh]
    fn = -np.einsum("tja,tja->tj", f, n)
    ft = np.linalg.norm(f + fn[..., None] * n, axis=-1)
    act = (fs.c[:, :Nh] > 0.5) & (fn > 0)
    ratio = np.where(act, ft / np.maximum(fs.model.mu[None, :Nh] * fn, 1e-300), 0.0)
    per_frame = ratio.max(axis=1, initial=0.0)
    return {"hand_friction_ratio_max": float(per_frame.max(initial=0.0)),
            "hand_friction_ratio_median": float(np.median(per_frame)) if len(per_frame)
            else 0.0}


def sliding_steps(s: WholeHandState) -> np.ndarray:
    """(T, N) whether each contact slides (more than SLIDE_STEP) from its frame to the next:
    the hand contacts by slip_step; table contacts are the force solve's own concern."""
    out = np.zeros((s.model.T, s.model.floating.N), dtype=bool)
    for j in range(s.model.Nh):
        step = slip_step(s, j)
        if step is not None:
            out[step[0], j] = np.linalg.norm(step[2], axis=1) > SLIDE_STEP
    return out


def contact_modes(s: WholeHandState, series: dict | None = None) -> dict[str, Any]:
    """Where the contacts lie on the fingertips, and how they move: per contact the rolling
    distance (its path over the object) and the true sliding distance (the object's material
    point at the contact minus the fingertip's, tangential, summed over the steps); a step
    that slides more than SLIDE_STEP must have kinetic friction opposing the slide. With a
    ``series`` dict, the cumulative rolling and sliding (T, N_h) go into it as well."""
    m = s.model
    fs = s.floating
    Nh = m.Nh
    act = fs.c[:, :Nh] > 0.5
    angle = np.zeros((m.T, Nh))
    rolling, sliding = np.zeros(Nh), np.zeros(Nh)
    roll_cum, slide_cum = np.zeros((m.T, Nh)), np.zeros((m.T, Nh))
    slides = kinetic = 0
    worst_angle_frame = 0
    for j, ck in enumerate(s.contacts):
        nu = np.linalg.norm(ck.u, axis=1)
        angle[:, j] = np.degrees(np.arccos(np.clip(ck.u[:, 0] / np.maximum(nu, 1e-12),
                                                   -1.0, 1.0)))
        step = slip_step(s, j)
        if step is None:
            continue
        t, n, slip_t = step
        size = np.linalg.norm(slip_t, axis=1)
        path = np.linalg.norm(fs.r[t + 1, j] - fs.r[t, j], axis=1)
        sliding[j], rolling[j] = float(size.sum()), float(path.sum())
        steps = np.zeros((2, m.T))
        steps[0, t + 1], steps[1, t + 1] = path, size
        roll_cum[:, j], slide_cum[:, j] = np.cumsum(steps, axis=1)
        f = fs.f[t, j]
        fn = -np.einsum("ta,ta->t", f, n)
        ft = f + fn[:, None] * n
        ftn = np.linalg.norm(ft, axis=1)
        cos = -np.einsum("ta,ta->t", ft, slip_t) / np.maximum(ftn * size, 1e-300)
        sl = size > SLIDE_STEP
        kin = (ftn >= KINETIC_RATIO_MIN * float(m.floating.mu[j]) * fn) & (
            cos >= np.cos(np.radians(KINETIC_ANGLE_MAX_DEG)))
        slides += int(sl.sum())
        kinetic += int((sl & kin).sum())
    # past the usable surface: the front hemisphere's 90 degrees, or none for a sphere
    limit = np.array([m.hand.fingers[ck.finger].tip_angle_max_deg for ck in s.contacts])
    if series is not None:
        series.update(rolling=roll_cum, sliding=slide_cum)
    masked = np.where(act, angle, 0.0)
    excess = np.where(act, angle - limit[None, :], -np.inf)
    if masked.size:
        worst_angle_frame = int(np.unravel_index(excess.argmax(), excess.shape)[0])
    return {"tip_angle_max_deg": float(masked.max(initial=0.0)),
            "tip_angle_excess_deg": float(excess.max(initial=-180.0)),
            "tip_angle_frame": worst_angle_frame,
            "rolling_per_contact": rolling.tolist(), "sliding_per_contact": sliding.tolist(),
            "rolling_total": float(rolling.sum()), "sliding_total": float(sliding.sum()),
            "sliding_max_per_contact": float(sliding.max(initial=0.0)),
            "finger_slides": slides, "finger_slides_kinetic": kinetic}


def rolling_check(s: WholeHandState, series: dict | None = None) -> dict[str, Any]:
    """Härtl's rolling kinematics as a cross-check (stages.lib.hands.rolling): each contact span,
    integrated by pure rolling from the plan's first frame of the span along the plan's
    object path, against the plan's joints and fingertip contact points. Exact agreement
    needs a finger whose rolling is determined by the object's motion (three joints); with
    fewer the rolling equations are solved in the least-squares sense, with more the
    smallest joint rates are taken. With a ``series`` dict, the integrated joint
    trajectories (T, nq; NaN where no contact span is) go into it."""
    m = s.model
    fs = s.floating
    Rb, bp = m.base_R, m.base_p
    qb = so3.from_matrix(Rb)
    p_palm = (fs.p - bp) @ Rb
    quat = so3.mul(so3.conj(qb)[None], fs.q)
    slices = m.hand.q_slices()
    q_roll = np.full(s.q.shape, np.nan)
    tip_err, joint_err = np.zeros(m.Nh), np.zeros(m.Nh)
    for j, ck in enumerate(s.contacts):
        f = m.hand.fingers[ck.finger]
        sl = slices[ck.finger]
        act = np.flatnonzero(fs.c[:, j] > 0.5)
        spans = np.split(act, np.flatnonzero(np.diff(act) > 1) + 1) if len(act) else []
        for span in spans:
            if len(span) < 2:
                continue
            rolled = rolling.integrate(f, m.floating.shape, s.q[span[0], sl], ck.u[span[0]],
                                       fs.r[span[0], j], m.floating.dt * span, p_palm[span],
                                       quat[span])
            q_roll[span, sl] = rolled.q
            plan_pt = (ck.p[span] - bp) @ Rb
            tip_err[j] = max(tip_err[j], float(np.linalg.norm(rolled.contact - plan_pt,
                                                              axis=1).max()))
            joint_err[j] = max(joint_err[j], float(np.degrees(np.abs(
                rolled.q - s.q[span, sl])).max()))
    if series is not None:
        series["q_rolled"] = q_roll
    return {"rolling_check_tip_error": tip_err.tolist(),
            "rolling_check_joint_error_deg": joint_err.tolist(),
            "rolling_check_tip_error_max": float(tip_err.max(initial=0.0)),
            "rolling_check_joint_error_max_deg": float(joint_err.max(initial=0.0))}


def verdict(valid: dict, hc: dict, rates: dict, pen: dict, modes: dict,
            infeasible: list) -> tuple[bool, str]:
    """Whether every bar holds, and the first one missed (with its figure and frame)."""
    checks = [
        (valid["valid"], "floating checks fail"),
        (not infeasible, f"no admissible forces at frames {list(infeasible)[:5]}"),
        (hc["tip_contact_distance_max"] <= TIP_TOL,
         f"tip-to-contact {hc['tip_contact_distance_max'] * 1e3:.2f} mm"),
        (pen["penetration_max"] <= PENETRATION_TOL,
         f"penetration {pen['penetration_max'] * 1e3:.2f} mm with the "
         f"{pen['penetration_with']} at frame {pen['penetration_at']:.2f}"),
        (hc["joint_limit_violation"] <= LIMIT_TOL,
         f"joint limits {hc['joint_limit_violation']:.3f} rad"),
        (rates["joint_speed_ratio_max"] <= 1.0,
         f"joint speed {rates['joint_speed_ratio_max']:.2f} of its limit at frame "
         f"{rates['joint_speed_frame']}"),
        (rates["joint_accel_ratio_max"] <= 1.0,
         f"joint acceleration {rates['joint_accel_ratio_max']:.2f} of its limit at frame "
         f"{rates['joint_accel_frame']}"),
        (rates["joint_step_max_deg"] <= JOINT_STEP_MAX_DEG,
         f"a joint turns {rates['joint_step_max_deg']:.1f} deg in one frame "
         f"({rates['joint_step_frame']})"),
        (modes["tip_angle_excess_deg"] <= 0.0,
         f"a contact {modes['tip_angle_max_deg']:.1f} deg from its fingertip's axis "
         f"(behind the front hemisphere) at frame {modes['tip_angle_frame']}"),
        (modes["finger_slides_kinetic"] == modes["finger_slides"],
         f"{modes['finger_slides'] - modes['finger_slides_kinetic']} sliding steps without "
         f"kinetic friction"),
        (hc["torque_ratio_max"] <= 1.0, f"torque {hc['torque_ratio_max']:.2f} of its limit"),
        (hc["finger_friction_ratio_max"] <= 1.0 + FINGER_CONE_SLACK,
         f"fingertip friction {hc['finger_friction_ratio_max']:.2f}"),
    ]
    failed = [why for ok, why in checks if not ok]
    return (not failed, "; ".join(failed))
