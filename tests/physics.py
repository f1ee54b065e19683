"""The physics of a plan, checked from its artifact arrays alone (independently of the
stage's own metrics): Newton-Euler, contacts on the surface and in their friction cones,
nothing from lifted contacts, table contacts on the table, the goal reached."""
from __future__ import annotations

from typing import Any

import numpy as np

# the bars only: every figure below is recomputed here from the arrays, not by the stage
from stages.contact.bars import (BALANCE_REL, CONTACT_SPEED_MAX, KINETIC_ANGLE_MAX_DEG,
                                 KINETIC_RATIO_MIN, PATH_POS_TOL, PATH_ROT_TOL_DEG,
                                 REVERSAL_MAX, SLIDE_STEP, STEP_ROT_SLACK_DEG,
                                 TABLE_POWER_MAX)
from stages.geometry import so3


def assert_plan_physics(a: dict[str, np.ndarray], meta: dict[str, Any], shape: Any) -> None:
    m, I, g = meta["mass"], np.asarray(meta["inertia"]), np.asarray(meta["gravity"])
    t, p, q = a["t"], a["object_pos"], a["object_quat"]
    dt = t[1] - t[0]
    c, f, r = a["contact_c"], a["contact_force_world"], a["contact_pos_local"]
    env = a["contact_is_environment"]
    assert set(np.unique(c)) <= {0.0, 1.0}  # snapped
    # Newton-Euler with the object at rest before and after the plan
    pad = np.vstack([p[:1], p, p[-1:]])
    acc = (pad[2:] - 2 * pad[1:-1] + pad[:-2]) / dt**2
    applied = c[..., None] * f
    lin = applied.sum(axis=1) + m * g - m * acc
    qpad = np.vstack([q[:1], q, q[-1:]])
    phi = so3.log(so3.mul(so3.conj(qpad[:-1]), qpad[1:]))  # body rotation of each step
    w_body = (phi[1:] + phi[:-1]) / (2 * dt)
    wd_body = (phi[1:] - phi[:-1]) / dt**2
    Ldot = wd_body @ I.T + np.cross(w_body, w_body @ I.T)
    arm = so3.rotate(q[:, None, :], r)
    ang = np.cross(arm, applied).sum(axis=1) - so3.rotate(q, Ldot)
    gn = np.linalg.norm(g)
    fb = 0.01 * m * gn if gn > 0 else 1e-3
    assert np.linalg.norm(lin, axis=1).max() <= fb
    assert np.linalg.norm(ang, axis=1).max() <= fb * shape.bounding_radius()
    # active contacts on the surface, inside their friction cones; inactive ones carry nothing
    active = c > 0.5
    sd = shape.signed_distance(r)
    assert np.abs(sd[active]).max() <= 1e-3
    n_world = so3.rotate(q[:, None, :], shape.project(r)[1])
    axis = np.where(env[None, :, None], np.array([0.0, 0.0, 1.0]), -n_world)
    mu = np.asarray(meta["contact_mu"])[None, :]
    fn = np.einsum("tja,tja->tj", f, axis)
    ft = np.linalg.norm(f - fn[..., None] * axis, axis=-1)
    assert np.all(fn[active] >= -1e-9)
    assert np.all(ft[active] <= mu.repeat(len(t), 0)[active] * fn[active] + 1e-6)
    assert np.linalg.norm(applied, axis=-1)[~active].max(initial=0.0) <= 1e-3
    if env.any():  # table contacts on the table
        h = meta["table_height"]
        wz = p[:, None, 2] + arm[..., 2]
        assert np.abs(wz - h)[active & env[None, :]].max(initial=0.0) <= 1e-3
    # the goal is reached
    assert np.linalg.norm(p[-1] - a["goal_pos"][-1]) <= 2e-3
    assert np.degrees(so3.quatdist(q[-1], a["goal_quat"][-1])) <= 2.0



def _angular(q: np.ndarray, dt: float, I: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Body angular velocity and dL/dt (body frame), the object at rest at both ends."""
    qpad = np.vstack([q[:1], q, q[-1:]])
    phi = so3.log(so3.mul(so3.conj(qpad[:-1]), qpad[1:]))
    w = (phi[1:] + phi[:-1]) / (2 * dt)
    wd = (phi[1:] - phi[:-1]) / dt**2
    return w, wd @ I.T + np.cross(w, w @ I.T)


def floating_executability(a: dict[str, np.ndarray], meta: dict[str, Any], shape: Any,
                           tracked: np.ndarray | None = None) -> dict[str, Any]:
    """The figures of DESIGN 11 for a floating plan, from its arrays alone (finite
    differences of the saved poses and contact points; no stage code but SO(3) helpers).

    ``tracked`` (T,) marks the frames whose pose the task commands (default: all)."""
    m, I, g = meta["mass"], np.asarray(meta["inertia"]), np.asarray(meta["gravity"])
    t, p, q = a["t"], a["object_pos"], a["object_quat"]
    T = len(t)
    dt = float(t[1] - t[0])
    c, f, r = a["contact_c"], a["contact_force_world"], a["contact_pos_local"]
    env = np.asarray(a["contact_is_environment"], dtype=bool)
    active = c > 0.5
    tracked = np.ones(T, dtype=bool) if tracked is None else np.asarray(tracked, dtype=bool)
    out: dict[str, Any] = {}
    # the commanded path at every frame, and no rotation per step beyond the commanded one
    dev_p = np.linalg.norm(p - a["goal_pos"], axis=1)
    dev_r = np.degrees(so3.quatdist(q, a["goal_quat"]))
    dev_p, dev_r = np.where(tracked, dev_p, 0.0), np.where(tracked, dev_r, 0.0)
    out["path_position_max"], out["path_position_frame"] = float(dev_p.max()), int(dev_p.argmax())
    out["path_rotation_max_deg"], out["path_rotation_frame"] = (float(dev_r.max()),
                                                                int(dev_r.argmax()))
    step = np.degrees(so3.quatdist(q[1:], q[:-1]))
    commanded = np.degrees(so3.quatdist(a["goal_quat"][1:], a["goal_quat"][:-1]))
    excess = step - (2 * commanded + STEP_ROT_SLACK_DEG)
    out["step_rotation_max_deg"] = float(step.max(initial=0.0))
    out["step_rotation_excess_deg"] = float(excess.max(initial=-np.inf)) if len(step) else 0.0
    out["step_rotation_frame"] = int(excess.argmax()) + 1 if len(step) else 0
    # Newton-Euler, relative to the weight (or the peak inertial load without gravity)
    pad = np.vstack([p[:1], p, p[-1:]])
    acc = (pad[2:] - 2 * pad[1:-1] + pad[:-2]) / dt**2
    applied = c[..., None] * f
    w, Ldot = _angular(q, dt, I)
    arm = so3.rotate(q[:, None, :], r)
    lin = np.linalg.norm(applied.sum(axis=1) + m * g - m * acc, axis=1)
    ang = np.linalg.norm(np.cross(arm, applied).sum(axis=1) - so3.rotate(q, Ldot), axis=1)
    gn = float(np.linalg.norm(g))
    radius = shape.bounding_radius()
    f_ref = m * gn if gn > 0 else max(float(np.linalg.norm(m * acc, axis=1).max()), 1e-12)
    # without gravity: the peak inertial load, its force at the largest radius for torque
    tau_ref = f_ref * radius if gn > 0 else max(float(np.linalg.norm(Ldot, axis=1).max()),
                                                 f_ref * radius)
    out["balance_force_rel"], out["balance_force_frame"] = (float(lin.max() / f_ref),
                                                            int(lin.argmax()))
    out["balance_torque_rel"], out["balance_torque_frame"] = (float(ang.max() / tau_ref),
                                                              int(ang.argmax()))
    # hand contacts: speed over the object, reversals of their path on it
    both = active[1:] & active[:-1]
    d = r[1:] - r[:-1]  # (T-1, N, 3) object frame
    speed = np.linalg.norm(d, axis=-1) / dt
    hand = both & ~env[None, :]
    out["contact_speed_max"] = float(speed[hand].max(initial=0.0))
    rev = np.zeros(0)
    if T > 2:
        dots = np.einsum("tja,tja->tj", d[1:], d[:-1])
        size = np.minimum(np.linalg.norm(d[1:], axis=-1), np.linalg.norm(d[:-1], axis=-1))
        keep = hand[1:] & hand[:-1] & (dots < 0)
        rev = size[keep]
    out["contact_reversal_max"] = float(rev.max(initial=0.0))
    out["contact_reversals"] = int((rev > REVERSAL_MAX).sum())
    # table contacts: slide with kinetic friction opposing the slide; never drive the object
    out.update(table_slides=0, table_slides_kinetic=0, table_power_max=0.0)
    if env.any():
        ez = np.array([0.0, 0.0, 1.0])
        R = so3.to_matrix(q)
        # the object's material point at the contact of frame t, at t-1 and t
        here = p[1:, None, :] + np.einsum("tab,tjb->tja", R[1:], r[1:])
        before = p[:-1, None, :] + np.einsum("tab,tjb->tja", R[:-1], r[1:])
        v = (here - before) / dt
        v_t = v - np.einsum("tja,a->tj", v, ez)[..., None] * ez
        fa = applied[1:]
        fn = np.einsum("tja,a->tj", fa, ez)
        ft = fa - fn[..., None] * ez
        mu = np.asarray(meta["contact_mu"])[None, :]
        on = both & env[None, :]
        slides = on & (np.linalg.norm(v_t, axis=-1) * dt > SLIDE_STEP)
        ftn, vn = np.linalg.norm(ft, axis=-1), np.linalg.norm(v_t, axis=-1)
        cosang = -np.einsum("tja,tja->tj", ft, v_t) / np.maximum(ftn * vn, 1e-300)
        kinetic = (ftn >= KINETIC_RATIO_MIN * mu * fn) & (
            cosang >= np.cos(np.radians(KINETIC_ANGLE_MAX_DEG)))
        power = np.einsum("tja,tja->tj", ft, v_t)
        out["table_slides"] = int(slides.sum())
        out["table_slides_kinetic"] = int((slides & kinetic).sum())
        out["table_power_max"] = float(power[on].max(initial=0.0))
    out["executable"] = bool(
        out["path_position_max"] <= PATH_POS_TOL and out["path_rotation_max_deg"] <= PATH_ROT_TOL_DEG
        and out["step_rotation_excess_deg"] <= 0.0
        and out["balance_force_rel"] <= BALANCE_REL and out["balance_torque_rel"] <= BALANCE_REL
        and out["contact_speed_max"] <= CONTACT_SPEED_MAX and out["contact_reversals"] == 0
        and out["table_slides_kinetic"] == out["table_slides"]
        and out["table_power_max"] <= TABLE_POWER_MAX)
    return out
