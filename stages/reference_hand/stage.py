"""Stage ``reference_hand``: an existing hand (``hand=karlsruhe|dlr2|human``) in place of
mechanism synthesis. The hand is placed at the task's base; each hand contact of the floating
plan is given a finger (the assignment with the least total reach miss at the first frame,
by IK); the hand's pose at the first frame is that IK. The outputs follow synthesis's
contract, so ``whole_hand`` takes either.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from omegaconf import OmegaConf

from pipeline.errors import StageFailed
from stages.lib.geometry import so3
from stages.lib.hands.assign import assign_fingers
from stages.lib.hands.export import write as write_hand
from stages.lib.hands.kinematics import hand_fk
from stages.lib.hands.reference import load
from stages.reference_hand.plots import first_frame
from stages.lib.tasks.model import ObjectModel, base_pose

#: a contact counts as reachable within this distance (m)
REACH_TOL = 1e-3


def run(ctx: Any) -> dict[str, Any]:
    task = OmegaConf.to_container(ctx.cfg.task, resolve=True)
    hand = load(OmegaConf.to_container(ctx.cfg.hand, resolve=True))
    plan = ctx.inputs["floating"].arrays()
    base_p, base_q = base_pose(task["base"])
    Rb = so3.to_matrix(base_q)
    hand_mask = ~plan["contact_is_environment"].astype(bool)
    r_tip = float(np.mean([f.tip_radius for f in hand.fingers]))
    centres = (plan["contact_pos_world"][0, hand_mask]
               + r_tip * plan["contact_normal_world"][0, hand_mask])
    targets = (centres - base_p) @ Rb
    try:
        finger, miss, q = assign_fingers(hand, targets, int(ctx.cfg.seed))
    except ValueError as exc:
        raise StageFailed(f"hand {hand.name}: {exc}", {"valid": False}) from None
    files = write_hand(hand, ctx.out)
    ctx.write_json("morphology.json", {**hand.to_dict(), "base_pos": base_p.tolist(),
                                       "base_quat": base_q.tolist()})
    tips = hand_fk(hand, q[None])[0] @ Rb.T + base_p
    shape = ObjectModel.from_config(OmegaConf.to_container(ctx.cfg.object, resolve=True)).shape
    first_frame(ctx.path("first_frame.png"), hand, q, shape,
                (plan["object_pos"][0] - base_p) @ Rb,
                Rb.T @ so3.to_matrix(plan["object_quat"][0]),
                (plan["contact_pos_world"][0, hand_mask] - base_p) @ Rb, finger,
                str(task["name"]))
    ctx.save_arrays(keyframe_index=np.array([0]), t=plan["t"][:1], q=q[None],
                    finger_of_contact=finger, fingertip_contact_world=tips[finger][None],
                    reach_miss=miss)
    ctx.meta.update(base_pos=base_p.tolist(), base_quat=base_q.tolist(), hand=hand.name,
                    hand_files={k: v.name for k, v in files.items()})
    metrics: dict[str, Any] = {"fingers": len(hand.fingers), "joints_total": int(hand.nq),
                               "contacts": int(hand_mask.sum()),
                               "reach_miss_max": float(miss.max(initial=0.0))}
    for j, (i, d) in enumerate(zip(finger, miss)):
        metrics[f"finger_of_contact{j}"] = int(i)
    bad = [j for j, d in enumerate(miss) if d > REACH_TOL]
    metrics["valid"] = not bad
    if bad:
        metrics["status"] = "unreachable"
        detail = ", ".join(f"contact {j} ({hand.fingers[finger[j]].name}: "
                           f"{miss[j] * 1e3:.1f} mm short)" for j in bad)
        raise StageFailed(f"the {hand.name} hand placed at the task's base cannot reach "
                          f"{detail} at t = 0", metrics)
    metrics["status"] = "ok"
    return metrics
