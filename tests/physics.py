"""The physics of a plan, checked from its artifact arrays alone (independently of the
stage's own metrics): Newton-Euler, contacts on the surface and in their friction cones,
nothing from lifted contacts, table contacts on the table, the goal reached; a floating
plan's executability (DESIGN 11) from finite differences of its poses and contacts; a
whole-hand plan's from pinocchio FK of the exported hand.urdf and coal distances at points
between the frames."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

# the bars only: every figure below is recomputed here from the arrays, not by the stage
from stages.lib.floating_model.bars import (BALANCE_REL, CONTACT_SPEED_MAX, JOINT_STEP_MAX_DEG,
                                 KINETIC_ANGLE_MAX_DEG, KINETIC_RATIO_MIN, PATH_POS_TOL,
                                 PATH_ROT_TOL_DEG, PENETRATION_TOL, REVERSAL_MAX, SLIDE_STEP,
                                 STEP_ROT_SLACK_DEG, TABLE_POWER_MAX, TIP_ANGLE_MAX_DEG,
                                 TIP_TOL)
from stages.lib.geometry import so3
from stages.lib.geometry.shapes import make_shape
from stages.lib.hands.collision import object_geometry  # the object's own coal shape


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


# --- whole-hand plans: pinocchio FK of the exported URDF, coal, the saved arrays ----------

def urdf_hand(entry: Any) -> dict[str, Any]:
    """What an outsider reads from ``hand.urdf``: the pinocchio model, each independent
    coordinate's joints with their mimic ratios, every link's collision capsule (the URDF
    cylinder with hemispherical ends, as the MJCF has it) and every tip sphere, and the
    joints' velocity limits."""
    import xml.etree.ElementTree as ET

    import pinocchio as pin

    path = Path(entry) / "hand.urdf"
    model = pin.buildModelFromUrdf(str(path))
    root = ET.parse(path).getroot()
    joints = [j for j in root.findall("joint") if j.get("type") == "revolute"]
    leaders = [j.get("name") for j in joints if j.find("mimic") is None]
    drive = np.zeros((model.nq, len(leaders)))  # pinocchio q = drive @ coordinates
    v_max = np.zeros(model.nq)  # per URDF joint
    for j in joints:
        idx = model.idx_qs[model.getJointId(j.get("name"))]
        mim = j.find("mimic")
        lead = j.get("name") if mim is None else mim.get("joint")
        k = leaders.index(lead)
        drive[idx, k] = 1.0 if mim is None else float(mim.get("multiplier"))
        v_max[idx] = float(j.find("limit").get("velocity"))
    bodies = []  # (pinocchio frame id, kind, radius, length, finger)
    joint_to = {j.find("child").get("link"): j for j in root.findall("joint")}

    def starts_on_palm(link: str) -> bool:
        """Whether a link starts on the palm: every joint between the palm and it but the
        first (which places the finger's base on the palm) sits at its parent's origin."""
        j = joint_to[link]
        while j.find("parent").get("link") != "palm":
            xyz = np.array(j.find("origin").get("xyz").split(), dtype=float)
            if np.abs(xyz).max() > 1e-12:
                return False
            j = joint_to[j.find("parent").get("link")]
        return True

    for link in root.findall("link"):
        name = link.get("name")
        geo = link.find("collision/geometry")
        if name == "palm" or geo is None:
            continue
        finger = name.rsplit("_", 1)[0]
        fid = model.getFrameId(name)
        cyl, sph = geo.find("cylinder"), geo.find("sphere")
        if cyl is not None:
            bodies.append((fid, "capsule", float(cyl.get("radius")), float(cyl.get("length")),
                           finger, starts_on_palm(name)))
        elif sph is not None:
            bodies.append((fid, "sphere", float(sph.get("radius")), 0.0, finger, False))
    return {"model": model, "drive": drive, "v_max": v_max, "bodies": bodies,
            "leaders": leaders}


def _poses(model: Any, q_pin: np.ndarray, frames: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """(S, F, 3, 3), (S, F, 3) placements of the frames, palm frame, for each row of q_pin."""
    import pinocchio as pin

    data = model.createData()
    R = np.zeros((len(q_pin), len(frames), 3, 3))
    p = np.zeros((len(q_pin), len(frames), 3))
    for s, qs in enumerate(q_pin):
        pin.framesForwardKinematics(model, data, qs)
        for k, fid in enumerate(frames):
            R[s, k] = data.oMf[fid].rotation
            p[s, k] = data.oMf[fid].translation
    return R, p


def whole_hand_executability(entry: Any, a: dict[str, np.ndarray], meta: dict[str, Any],
                             shape: Any, table_height: float | None,
                             samples: int = 8) -> dict[str, Any]:
    """DESIGN 11's figures for a whole-hand plan from its arrays and ``hand.urdf`` alone:
    joint steps, speeds and accelerations; penetration at ``samples`` points between frames
    (q linear, the object's position linear and its orientation by slerp); contacts on the
    tip's front hemisphere; the true slip of each active contact (the object's material point
    minus the fingertip's) against its rolling path, and whether each slide is kinetic."""
    import coal

    h = urdf_hand(entry)
    model, drive = h["model"], h["drive"]
    morph = json.loads((Path(entry) / "morphology.json").read_text())
    q, t = a["q"], a["t"]
    dt = float(t[1] - t[0])
    T = len(t)
    out: dict[str, Any] = {}
    dq = np.diff(q, axis=0)
    out["joint_step_max_deg"] = float(np.degrees(np.abs(dq)).max(initial=0.0))
    speed = np.abs(dq @ drive.T) / dt  # every URDF joint, followers through their mimic
    out["joint_speed_ratio_max"] = float((speed / h["v_max"][None, :]).max(initial=0.0))
    a_max = np.concatenate([np.broadcast_to(np.asarray(f["a_max"], float), (len(f["q_min"]),))
                            for f in morph["fingers"]])
    qp = np.vstack([q[:1], q, q[-1:]])  # at rest before and after the plan
    acc = np.abs(qp[2:] - 2 * qp[1:-1] + qp[:-2]) / dt**2
    out["joint_accel_ratio_max"] = float((acc / a_max[None, :]).max(initial=0.0))
    # penetration between frames
    Rb = so3.to_matrix(np.asarray(meta["base_quat"]))
    bp = np.asarray(meta["base_pos"])
    s = np.arange(samples + 1) / (samples + 1)
    tt = np.repeat(np.arange(T - 1), len(s))
    ss = np.tile(s, T - 1)
    tt, ss = np.append(tt, T - 1), np.append(ss, 0.0)
    nxt = np.minimum(tt + 1, T - 1)
    qs = (1 - ss)[:, None] * q[tt] + ss[:, None] * q[nxt]
    ps = (1 - ss)[:, None] * a["object_pos"][tt] + ss[:, None] * a["object_pos"][nxt]
    quat = so3.slerp(a["object_quat"][tt], a["object_quat"][nxt], ss)
    frames = [b[0] for b in h["bodies"]]
    R, P = _poses(model, qs @ drive.T, frames)
    geoms = [coal.Capsule(b[2], b[3]) if b[1] == "capsule" else coal.Sphere(b[2])
             for b in h["bodies"]]
    # a URDF cylinder is centred at half the link's length along x, its axis z turned to x
    rot = so3.to_matrix(so3.from_axis_angle(np.array([0.0, 1.0, 0.0]), np.pi / 2))
    og = object_geometry(shape)
    side = 1.0 if float(np.mean((a["object_pos"] - bp) @ Rb[:, 2])) >= 0 else -1.0
    fixed = [("palm", coal.Halfspace(np.array([0.0, 0.0, side]), 0.0))]
    if table_height is not None:
        fixed.append(("table", coal.Halfspace(Rb.T @ np.array([0.0, 0.0, 1.0]),
                                              float(table_height) - bp[2])))
    req, res = coal.DistanceRequest(), coal.DistanceResult()
    req.enable_signed_distance = True

    def tf(Rm: np.ndarray, pv: np.ndarray) -> Any:
        x = coal.Transform3s()
        x.setRotation(Rm)
        x.setTranslation(pv)
        return x

    def pen(g1, T1, g2, T2) -> float:
        res.clear()
        return -float(coal.distance(g1, T1, g2, T2, req, res))

    eye = tf(np.eye(3), np.zeros(3))
    worst, worst_at = -np.inf, (0, "")
    for k in range(len(tt)):
        Tob = tf(Rb.T @ so3.to_matrix(quat[k]), Rb.T @ (ps[k] - bp))
        tfs = []
        for b, (fid, kind, rad, L, finger, on_palm) in enumerate(h["bodies"]):
            if kind == "capsule":
                tfs.append(tf(R[k, b] @ rot, P[k, b] + R[k, b] @ [0.5 * L, 0.0, 0.0]))
            else:
                tfs.append(tf(R[k, b], P[k, b]))
        for b, body in enumerate(h["bodies"]):
            cands = [(pen(geoms[b], tfs[b], og, Tob), "object")]
            for name, g in fixed:
                if not (name == "palm" and body[5]):
                    cands.append((pen(geoms[b], tfs[b], g, eye), name))
            for c in range(b + 1, len(geoms)):
                if h["bodies"][c][4] != body[4]:
                    cands.append((pen(geoms[b], tfs[b], geoms[c], tfs[c]), "link"))
            for v, what in cands:
                if v > worst:
                    worst, worst_at = v, (float(tt[k] + ss[k]), what)
    out["subframe_penetration_max"] = float(worst)
    out["subframe_penetration_at"] = worst_at
    # contacts: the fingertip's material point (pinocchio FK of the tip frame), the front
    # hemisphere, true slip against rolling
    foc, u = a["finger_of_contact"], a["fingertip_offset_local"]
    names = [f["name"] for f in morph["fingers"]]
    tips = [model.getFrameId(f"{names[i]}_tip") for i in foc]
    Rt, Pt = _poses(model, q @ drive.T, tips)  # (T, Nh, ...)
    Nh = len(foc)
    c = a["contact_c"][:, :Nh] > 0.5
    back = np.degrees(np.arccos(np.clip(u[..., 0] / np.maximum(
        np.linalg.norm(u, axis=-1), 1e-12), -1.0, 1.0)))
    out["tip_angle_max_deg"] = float(back[c].max(initial=0.0))
    # the usable surface: the front hemisphere (90 deg), or all of a sphere
    usable = np.array([TIP_ANGLE_MAX_DEG if morph["fingers"][i].get("tip_surface", "hemisphere")
                       == "hemisphere" else 180.0 for i in foc])
    out["tip_angle_excess_deg"] = float(np.where(c, back - usable[None, :], -180.0).max(
        initial=-180.0))
    finger_pt = np.einsum("tjab,tjb->tja", Rt, u) + Pt  # palm frame
    world = finger_pt @ Rb.T + bp
    out["tip_contact_distance_max"] = float(np.linalg.norm(
        world - a["contact_pos_world"][:, :Nh], axis=-1)[c].max(initial=0.0))
    Ro = so3.to_matrix(a["object_quat"])
    r = a["contact_pos_local"][:, :Nh]
    both = c[1:] & c[:-1]
    obj_move = (np.einsum("tab,tjb->tja", Ro[1:], r[:-1]) + a["object_pos"][1:, None]
                - np.einsum("tab,tjb->tja", Ro[:-1], r[:-1]) - a["object_pos"][:-1, None])
    fin_next = (np.einsum("tjab,tjb->tja", Rt[1:], u[:-1]) + Pt[1:]) @ Rb.T + bp
    fin_move = fin_next - world[:-1]
    n = a["contact_normal_world"][:-1, :Nh]
    slip = obj_move - fin_move
    slip_t = slip - np.einsum("tja,tja->tj", slip, n)[..., None] * n
    sl = np.linalg.norm(slip_t, axis=-1) * both
    roll = np.linalg.norm(np.diff(r, axis=0), axis=-1) * both
    out["sliding_per_contact"] = sl.sum(axis=0).tolist()
    out["rolling_per_contact"] = roll.sum(axis=0).tolist()
    f = a["contact_force_world"][:-1, :Nh]
    fn = -np.einsum("tja,tja->tj", f, n)  # the outward normal n: the finger pushes along -n
    ft = f + fn[..., None] * n
    mu = np.asarray(meta["contact_mu"])[None, :Nh]
    slides = both & (np.linalg.norm(slip_t, axis=-1) > SLIDE_STEP)
    ftn = np.linalg.norm(ft, axis=-1)
    cosang = -np.einsum("tja,tja->tj", ft, slip_t) / np.maximum(
        ftn * np.linalg.norm(slip_t, axis=-1), 1e-300)
    kinetic = (ftn >= KINETIC_RATIO_MIN * mu * fn) & (
        cosang >= np.cos(np.radians(KINETIC_ANGLE_MAX_DEG)))
    out["finger_slides"] = int(slides.sum())
    out["finger_slides_kinetic"] = int((slides & kinetic).sum())
    return out


def assert_executability_bars(e: dict[str, Any]) -> None:
    """whole_hand_executability's figures ``e`` within DESIGN 11's bars."""
    assert e["joint_step_max_deg"] <= JOINT_STEP_MAX_DEG, e
    assert e["joint_speed_ratio_max"] <= 1.0 and e["joint_accel_ratio_max"] <= 1.0, e
    assert e["subframe_penetration_max"] <= PENETRATION_TOL, e
    assert e["tip_angle_excess_deg"] <= 0.0, e
    assert e["tip_contact_distance_max"] <= TIP_TOL, e
    assert e["finger_slides_kinetic"] == e["finger_slides"], e


def assert_executable(entry: Path, a: dict, meta: dict, cfg: Any) -> dict[str, Any]:
    """DESIGN 11 for the whole-hand entry of a run with config ``cfg``, from the artifact and
    hand.urdf alone, every figure within its bar; returns the figures."""
    shape = make_shape(dict(cfg.object))
    table = float(cfg.task.table.height) if cfg.task.get("table") is not None else None
    e = whole_hand_executability(entry, a, meta, shape, table)
    assert_executability_bars(e)
    # the stage reports the same sliding and rolling as the independent check
    metrics = json.loads((entry / "metrics.json").read_text())
    assert np.allclose(metrics["sliding_per_contact"], e["sliding_per_contact"], atol=1e-6)
    assert np.allclose(metrics["rolling_per_contact"], e["rolling_per_contact"], atol=1e-6)
    return e
