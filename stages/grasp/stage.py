"""Stage ``grasp`` (``pipeline=grasp grasp=<name>``): one grasp of the taxonomy (the
``grasp`` config group, after Cutkosky's tree, which 003 follows) made by a reference hand.

In: the grasp (its object and the object's pose in the palm frame, the fingers that take
part, their starting posture and closing rates), the hand (``hand=human`` by default, either
side), ``stage.grasp``.

The fingers close by wrapping (:mod:`stages.lib.hands.wrapping`): each until every one of its
links touches the object or its joints reach their limits. The closed grasp is then analysed
(:mod:`stages.lib.grasp_analysis.hand_grasp`): its contacts on every phalanx, the L1 epsilon
and volume (pyramid and exact cones), force closure, the joint torques that hold the object's
weight and a disturbance along each palm-frame direction, and each contact's pad pressure.

Out: ``artifact.npz`` (the closing path, the closed posture, the contacts with their forces
and pressures), ``contacts.json``, ``dexterity.json`` (each finger's fingertip
manipulability at the closed posture: Yoshikawa's measure and its velocity ellipsoid), ``grasp.png`` (the closed hand with its contacts coloured
by pressure) and ``hand.urdf``/``hand.xml``/``morphology.json``.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from omegaconf import OmegaConf

from pipeline.errors import StageFailed
from pipeline.schema import ObjectConfig
from stages.lib.geometry import so3
from stages.lib.grasp_analysis.hand_grasp import (DIRECTIONS, Holder, contact_jacobian, hertz,
                                                  manipulability, quality)
from stages.lib.hands.collision import object_geometry
from stages.lib.hands.export import write as write_hand
from stages.lib.hands.mirror import SIDE_NORMAL, reflection
from stages.lib.hands.reference import load
from stages.lib.hands.wrapping import wrap
from stages.lib.tasks.model import GRAVITY, ObjectModel, start_quat


def postures(hand: Any, grasp: dict, params: dict) -> tuple[np.ndarray, np.ndarray]:
    """The starting posture and closing rates: a taking-part finger starts where the grasp
    says (else at zero) and closes at its rates (else ``stage.grasp.closing``); any other
    finger is held where the grasp puts it (else at ``stage.grasp.aside``, out of the way)."""
    q0, rate = np.zeros(hand.nq), np.zeros(hand.nq)
    start, closing = grasp.get("start") or {}, grasp.get("closing") or {}
    for f, s in zip(hand.fingers, hand.q_slices()):
        taking_part = f.name in grasp["fingers"]
        default = np.zeros(f.dof) if taking_part else np.radians(params["aside_deg"])
        q0[s] = np.radians(start[f.name]) if f.name in start else default
        if taking_part:
            rate[s] = closing.get(f.name, params["closing"])
    return q0, rate


def run(ctx: Any) -> dict[str, Any]:
    grasp = OmegaConf.to_container(ctx.cfg.grasp, resolve=True)
    params = OmegaConf.to_container(ctx.cfg.stage.grasp, resolve=True)
    hand = load(OmegaConf.to_container(ctx.cfg.hand, resolve=True))
    names = [f.name for f in hand.fingers]
    missing = [n for n in grasp["fingers"] if n not in names]
    if missing:
        raise StageFailed(f"the {hand.name} hand has no finger {', '.join(missing)} "
                          f"(it has {', '.join(names)})", {"valid": False})
    # the object's schema gives what the grasp leaves out (its density)
    obj = ObjectModel.from_config(OmegaConf.to_container(OmegaConf.merge(
        OmegaConf.structured(ObjectConfig), grasp["object"])))
    geom = object_geometry(obj.shape)
    pose = grasp["pose"]
    p = np.asarray(pose["pos"], dtype=float)
    R = so3.to_matrix(start_quat(pose))
    if ctx.cfg.hand.get("side") == "left":
        # a grasp is written for the right hand: the left one's object is its mirror image
        # (the objects are primitives, symmetric about their own axes)
        M = reflection(SIDE_NORMAL)
        p, R = M @ p, M @ R @ M
    q0, rate = postures(hand, grasp, params)
    try:
        w = wrap(hand, q0, rate, geom, R, p, step=np.radians(params["step_deg"]),
                 max_steps=int(params["max_steps"]), touch=float(params["touch"]),
                 tolerance=float(params["tolerance"]))
    except ValueError as exc:
        raise StageFailed(f"grasp {grasp['name']}: {exc}", {"valid": False}) from None
    touches = w.touches
    points = np.array([t.contact.point2 for t in touches]).reshape(-1, 3)
    normals = np.array([t.contact.normal for t in touches]).reshape(-1, 3)
    mu = np.full(len(touches), float(params["mu"]))
    length = float(params.get("torque_length") or obj.shape.bounding_radius())
    Q = quality(points, normals, mu, p, length)
    jac = [contact_jacobian(hand, w.q, t.finger, t.link, t.contact.point1) for t in touches]
    weight = obj.mass * GRAVITY * np.asarray(grasp.get("gravity", [0.0, 0.0, -1.0]), float)
    holder = Holder(points, normals, mu, p, jac, hand.tau_max)
    held = holder(np.r_[weight, 0.0, 0.0, 0.0])
    push = float(params["disturbance"])
    worst = max(holder(np.r_[weight + push * d, 0.0, 0.0, 0.0]).torque_ratio
                for d in DIRECTIONS)
    fn = np.einsum("ij,ij->i", held.forces, normals) if len(touches) else np.zeros(0)
    radius = np.array([hand.fingers[t.finger].tip_radius if t.link >= hand.fingers[
        t.finger].joints else hand.fingers[t.finger].link_radius for t in touches])
    a, p_mean, p_peak = hertz(fn, radius, float(params["pad_modulus"]),
                              float(params["pad_poisson"]))
    taking = [hand.fingers.index(f) for f in hand.fingers if f.name in grasp["fingers"]]
    # dexterity at the closed posture: each taking-part finger's tip manipulability
    from stages.lib.hands.kinematics import finger_fk

    dexterity = {}
    for j in taking:
        st = finger_fk(hand.fingers[j], w.q[None, hand.q_slices()[j]])
        m, axes = manipulability(contact_jacobian(hand, w.q, j, hand.fingers[j].joints,
                                                  st.tip[0])[:, hand.q_slices()[j]])
        dexterity[names[j]] = {"manipulability": m, "velocity_axes": axes.tolist()}
    touching = {t.finger for t in touches}
    untouched = [names[j] for j in taking
                 if j not in touching and not all(
                     w.stop[k] == "limit" for k in range(hand.q_slices()[j].start,
                                                          hand.q_slices()[j].stop)
                     if rate[k] != 0)]
    bystanders = sorted({names[t.finger] for t in touches} - set(grasp["fingers"]))
    prehensile = bool(grasp["taxonomy"]["prehensile"])
    files = write_hand(hand, ctx.out)
    ctx.write_json("morphology.json", hand.to_dict())
    rows = [{"finger": names[t.finger], "link": t.link, "body": t.body,
             "point": t.contact.point2.tolist(), "normal": t.contact.normal.tolist(),
             "penetration": float(t.contact.penetration), "force": held.forces[i].tolist(),
             "normal_force": float(fn[i]), "pad_radius": float(a[i]),
             "pressure_mean": float(p_mean[i]), "pressure_peak": float(p_peak[i])}
            for i, t in enumerate(touches)]
    ctx.write_json("dexterity.json", {
        "units": "m^3/s^3 per (rad/s)^3; semi-axes m/s per rad/s",
        "fingers": dexterity})
    ctx.write_json("contacts.json", {"units": "m, N, Pa (palm frame)", "contacts": rows,
                                     "stop": dict(zip(coordinate_names(hand), w.stop))})
    ctx.save_arrays(path=w.path, q_start=q0, q=w.q, closing=rate,
                    contact_point=points, contact_normal=normals,
                    contact_force=held.forces.reshape(-1, 3),
                    contact_finger=np.array([t.finger for t in touches], int),
                    contact_link=np.array([t.link for t in touches], int),
                    pressure_peak=p_peak, object_pos=p, object_R=R)
    ctx.meta.update(hand=hand.name, grasp=grasp["name"], taxonomy=grasp["taxonomy"],
                    hand_files={k: v.name for k, v in files.items()})
    from stages.grasp.plots import closed_grasp

    closed_grasp(ctx.path("grasp.png"), hand, w.q, obj.shape, p, R, points, p_peak,
                 f"{grasp['name']} ({hand.name})")
    metrics: dict[str, Any] = {
        "fingers": len(grasp["fingers"]), "contacts": len(touches),
        "phalanges_touching": len({(t.finger, t.link) for t in touches}),
        "penetration_max": float(w.penetration_max) if touches else 0.0,
        "steps": int(len(w.path) - 1),
        "epsilon": Q.epsilon, "volume": Q.volume, "epsilon_exact": Q.epsilon_exact,
        "force_closure": Q.force_closure, "prehensile": prehensile,
        "torque_ratio_weight": held.torque_ratio, "torque_ratio_disturbed": worst,
        "pressure_peak_max": float(p_peak.max(initial=0.0)),
        "manipulability_min": min((d["manipulability"] for d in dexterity.values()),
                                  default=0.0),
        "fingers_short": len(untouched), "bystanders": len(bystanders)}
    why = []
    if untouched:
        why.append(f"{', '.join(untouched)} neither touches the object nor reaches its "
                   "limits")
    if bystanders:
        why.append(f"{', '.join(bystanders)} touches the object without taking part")
    if w.penetration_max > float(params["penetration_max"]):
        why.append(f"a link is {w.penetration_max * 1e3:.2f} mm inside the object")
    if prehensile and not Q.force_closure:
        why.append("no force closure")
    if not np.isfinite(held.torque_ratio):
        why.append("no contact forces hold the object's weight")
    if why:
        metrics["status"] = "short"
        raise StageFailed(f"grasp {grasp['name']}: " + "; ".join(why), metrics)
    metrics["status"] = "ok"
    return metrics


def coordinate_names(hand: Any) -> list[str]:
    return [f"{f.name}_q{i}" for f in hand.fingers for i in range(f.dof)]
