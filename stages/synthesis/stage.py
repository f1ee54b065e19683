"""Stage ``synthesis``: mechanism synthesis of 000 ("Step 2").

One finger per hand contact of the floating plan. Keyframes are chosen from the plan; the
continuous problem (``problem``, ``collision_term``) optimises each finger's base position,
joint axes and segment lengths with the joint poses and fingertip contact points at the
keyframes; the design loop adds joints where tracking or controllability fall short. Writes
the hand (URDF, MJCF, morphology.json), keyframe arrays, metrics, a figure and an MCAP scene.
"""
from __future__ import annotations

import json
from typing import Any

import numpy as np

from pipeline.errors import StageFailed
from pipeline.progress import counter
from stages.lib.geometry import so3
from stages.lib.hands.bars import KEYFRAME_LIMIT_TOL, KEYFRAME_PENETRATION_TOL
from stages.lib.hands.export import write as write_hand
from stages.lib.hands.kinematics import hand_fk
from stages.nodes import stage_nodes
from stages.synthesis.plots import keyframe_figure
from stages.synthesis.scene import write_scene
from stages.lib.mechanism.solve import (contact_points, design_loop, keyframe_q, max_penetration,
                                 obstacles, plan_in_palm, select_keyframes, to_hand)
from stages.lib.tasks.model import ObjectModel, base_pose


def _mapper():
    """Run the multi-start on the Dask client of this process when there is one (a script
    that drives the pipeline under a ``distributed.Client``). Inside a Dask worker (a sweep
    job, the regression) the starts run in turn: the cluster is already busy with the jobs,
    and starts that shared the worker's process would only contend for its GIL."""
    from pipeline.cluster import current

    kind, client = current()
    if kind != "client":
        return None

    def run(fn, args):
        return client.gather([client.submit(fn, *a, pure=False) for a in args])

    return run


def keyframes_rendered(ctx: Any, hand: Any, base_p: np.ndarray, base_q: np.ndarray,
                       obj_cfg: Any, task: Any, q: np.ndarray, object_pos: np.ndarray,
                       object_quat: np.ndarray) -> bool:
    """``keyframes_render.png``: the keyframes as MuJoCo renders the hand and the object,
    beside the stick figures of ``keyframes.png``; where no renderer can be had, a line in
    the log and none."""
    from stages.lib.physics import render

    try:
        strip = render.keyframe_strip(hand, base_p, base_q, ObjectModel.from_config(obj_cfg),
                                      task.get("table"), q, object_pos, object_quat)
    except render.RenderUnavailable as exc:
        ctx.log(f"the keyframes are not rendered: {exc}")
        return False
    render.write_still(ctx.path("keyframes_render.png"), strip)
    return True


def run(ctx: Any) -> dict[str, Any]:
    task, obj_cfg, params, budget = stage_nodes(ctx, "synthesis")
    entry = ctx.inputs["floating"]
    plan = entry.arrays()
    meta = entry.meta
    shape = ObjectModel.from_config(obj_cfg).shape
    base_p, base_q = base_pose(task["base"])
    hand_mask = ~plan["contact_is_environment"].astype(bool)
    frames = select_keyframes(plan["contact_c"][:, hand_mask], int(budget["keyframes"]))
    P = plan_in_palm(plan, base_p, base_q, frames)
    palm_radius = float(task["base"]["radius"])
    g = float(np.linalg.norm(meta["gravity"]))
    force_scale = max(meta["mass"] * g, float(np.abs(P.forces).max()), 1e-3)
    rounds = int(params["max_joints"]) - int(params["start_joints"]) + 1
    with counter("synthesis rounds", rounds + 1, enabled=ctx.progress) as advance:
        def log(msg: str) -> None:  # each round's line, and a step of the bar on a terminal
            ctx.log(msg)
            advance()

        best, attempts = design_loop(P, shape, task.get("table"), params, palm_radius,
                                     force_scale, int(ctx.cfg.seed),
                                     float(budget["iteration_scale"]), mapper=_mapper(), log=log)
    hand = to_hand(best, palm_radius, float(params["density"]), float(params["v_max"]),
                   float(params["a_max"]))
    q = keyframe_q(best)
    pts_palm = contact_points(best)
    Rb = so3.to_matrix(base_q)
    pts_world = np.einsum("ij,knj->kni", Rb, pts_palm) + base_p
    tips_palm = hand_fk(hand, q)
    files = write_hand(hand, ctx.out)
    ctx.write_json("morphology.json", {**hand.to_dict(), "base_pos": base_p.tolist(),
                                       "base_quat": base_q.tolist()})
    ctx.path("attempts.json").write_text(json.dumps(
        [{"round": a.round, "seed": a.seed, "variant": a.variant, "joints": a.dofs, "cost": a.cost,
          "tracking_max_m": max(a.tracking), "controllability_max": max(a.ratio)}
         for a in attempts], indent=2) + "\n")
    obst = obstacles(P, shape, task.get("table"))
    pen = max_penetration(hand, q, obst)
    viol = float(np.max(np.maximum(hand.q_min - q, q - hand.q_max), initial=0.0))
    ctx.save_arrays(keyframe_index=frames, t=P.times, q=q, fingertip_contact_world=pts_world,
                    fingertip_contact_palm=pts_palm, fingertip_centre_palm=tips_palm,
                    target_contact_palm=P.targets, contact_c=P.c, contact_force_palm=P.forces,
                    fingertip_offset_local=np.stack([v["u"] for v in best.model.split(best.x)],
                                                    axis=1),
                    finger_of_contact=np.arange(hand_mask.sum()))
    ctx.meta.update(base_pos=base_p.tolist(), base_quat=base_q.tolist(),
                    hand_files={k: v.name for k, v in files.items()})
    keyframe_figure(ctx.path("keyframes.png"), hand, q, P, shape, str(task["name"]))
    rendered = keyframes_rendered(ctx, hand, base_p, base_q, obj_cfg, task, q,
                                  plan["object_pos"][frames], plan["object_quat"][frames])
    write_scene(ctx.path("scene.mcap"), hand, q, P, shape, base_p, base_q)
    act = P.c > 0.5
    # the joints' speed from keyframe to keyframe against the drives' limit
    speed = np.abs(np.diff(q, axis=0)) / np.diff(P.times)[:, None] / hand.v_max[None, :]
    metrics: dict[str, Any] = {
        "keyframes": int(len(frames)), "keyframes_rendered": rendered,
        "fingers": len(hand.fingers),
        "joints_total": int(hand.nq), "rounds": int(best.round + 1),
        "attempts": len(attempts), "cost": float(best.cost),
        "tracking_max": float(max(best.tracking)), "penetration_max": pen,
        "joint_limit_violation": viol, "controllability_max": float(max(best.ratio)),
        "active_fraction": float(act.mean()),
        "keyframe_speed_ratio_max": float(speed.max(initial=0.0)),
    }
    for i, f in enumerate(hand.fingers):
        metrics[f"joints_finger{i}"] = f.dof
        metrics[f"tracking_finger{i}"] = best.tracking[i]
        metrics[f"controllability_finger{i}"] = best.ratio[i]
    ok = (metrics["tracking_max"] <= float(params["track_tol"])
          and pen <= KEYFRAME_PENETRATION_TOL and viol <= KEYFRAME_LIMIT_TOL
          and metrics["controllability_max"] <= float(params["ratio_tol"]))
    metrics["valid"] = bool(ok)
    if not ok:
        reason = (f"design falls short: tracking {metrics['tracking_max'] * 1e3:.2f} mm, "
                  f"penetration {pen * 1e3:.2f} mm, joint limits {viol:.3f} rad, "
                  f"controllability {metrics['controllability_max']:.3f}")
        if params.get("on_short", "fail") == "continue":
            # the whole-hand stage re-fits the motion to this hand and checks it on its own
            # bars; the design is kept, marked short
            metrics.update(status="short", reason=reason)
            return metrics
        metrics["status"] = "invalid"
        raise StageFailed(reason, metrics)
    return metrics
