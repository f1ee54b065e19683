"""Stage ``shared_hand`` (``hand.kind: shared``): the hand that ``python -m pipeline
multitask=...`` designed for several tasks at once, in place of this task's own synthesis.
It reads the design (``hand.design``), checks that the design was made from this task's
floating plan (the same cache key), and gives ``whole_hand`` the hand with this task's
keyframes and joint poses and the finger that serves each contact, in synthesis's contract.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import OmegaConf

from pipeline.errors import StageFailed
from stages.lib.mechanism.shared import read
from stages.lib.hands.export import write as write_hand
from stages.lib.hands.morphology import Hand


def run(ctx: Any) -> dict[str, Any]:
    hand_cfg = OmegaConf.to_container(ctx.cfg.hand, resolve=True)
    name = str(ctx.cfg.task.name)
    doc = read(Path(str(hand_cfg["design"])))
    mine = doc["tasks"].get(name)
    if mine is None:
        raise StageFailed(f"the shared hand was designed for {', '.join(doc['tasks'])}, not "
                          f"for {name}", {"status": "failed"})
    if mine["floating_key"] != ctx.inputs["floating"].key:
        raise StageFailed(f"the shared hand was designed from another floating plan of {name} "
                          "(other settings); design it again with python -m pipeline "
                          "multitask=...", {"status": "failed"})
    hand = Hand.from_dict(doc["hand"])
    files = write_hand(hand, ctx.out)
    ctx.write_json("morphology.json", {**hand.to_dict(), "base_pos": doc["base_pos"],
                                       "base_quat": doc["base_quat"]})
    ctx.save_arrays(keyframe_index=np.asarray(mine["keyframe_index"], np.int64),
                    t=np.asarray(mine["t"], float), q=np.asarray(mine["q"], float),
                    finger_of_contact=np.asarray(mine["finger_of_contact"], np.int64))
    ctx.meta.update(base_pos=doc["base_pos"], base_quat=doc["base_quat"],
                    hand_files={k: v.name for k, v in files.items()},
                    design=str(hand_cfg["design"]), tasks=list(doc["tasks"]))
    metrics: dict[str, Any] = {"fingers": len(hand.fingers), "joints_total": int(hand.nq),
                               "tasks": len(doc["tasks"]),
                               "tracking_max": float(mine["tracking_max"]),
                               "status": "ok", "converged": True, "valid": True}
    for i, f in enumerate(hand.fingers):
        metrics[f"joints_finger{i}"] = int(f.dof)
    ctx.log(f"the hand designed for {', '.join(doc['tasks'])}: joints "
            f"{json.dumps(doc['joints_per_finger'])}")
    return metrics
