"""A shared hand's design on disk: what ``python -m pipeline multitask=...`` computes once
(stages.lib.mechanism.multitask over every task's floating plan) and each task's ``shared_hand``
stage reads back. ``design.json`` holds the hand (morphology, palm pose) and, per task, the
floating plan's cache key it was designed from, its keyframes, their joint poses and which
finger serves each of its contacts; the hand's URDF and MJCF are written beside it."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from stages.lib.mechanism.multitask import TaskPlan, design
from stages.lib.mechanism.solve import keyframe_q, to_hand
from stages.lib.hands.export import write as write_hand
from stages.lib.tasks.model import ObjectModel, base_pose

DESIGN_FILE = "design.json"


def build(inputs: Sequence[Mapping[str, Any]], params: Mapping[str, Any],
          budget: Mapping[str, Any], seed: int, out: Path,
          log: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Design one hand for every task of ``inputs`` (each: ``task`` and ``object`` config
    nodes, ``floating`` its floating stage's cache entry) with ``stage.synthesis`` params and
    ``profile.shared_design`` budget; write it to ``out``; return its figures."""
    tasks, keys = [], []
    for item in inputs:
        task, entry = item["task"], item["floating"]
        base_p, base_q = base_pose(task["base"])
        meta = entry.meta
        tasks.append(TaskPlan(str(task["name"]), entry.arrays(),
                              ObjectModel.from_config(item["object"]).shape, task.get("table"),
                              base_p, base_q, float(meta["mass"]),
                              float(np.linalg.norm(meta["gravity"]))))
        keys.append(entry.key)
    bases = {json.dumps(dict(t["task"]["base"]), sort_keys=True) for t in inputs}
    if len(bases) != 1:
        raise ValueError("the tasks place the hand's base differently (task.base); one hand "
                         "needs one base")
    palm_radius = float(inputs[0]["task"]["base"]["radius"])
    best, attempts, comb = design(tasks, params, budget["keyframes"], palm_radius, seed,
                                  float(budget["iteration_scale"]), log=log)
    hand = to_hand(best, palm_radius, float(params["density"]), float(params["v_max"]),
                   float(params["a_max"]))
    hand.name = "shared"
    q = keyframe_q(best)
    per_task = {}
    for t, key, (a, b), order, own in zip(tasks, keys, comb.spans, comb.order, comb.keyframes):
        per_task[t.name] = {
            "floating_key": key, "keyframe_index": own.frames.tolist(),
            "t": own.times.tolist(), "q": q[a:b].tolist(),
            # finger_of_contact[c]: the finger serving the task's hand contact c
            "finger_of_contact": np.argsort(order).tolist(),
            "tracking_max": float(max(_tracking(best, a, b))),
        }
    out.mkdir(parents=True, exist_ok=True)
    write_hand(hand, out)
    base_p, base_q = tasks[0].base_p, tasks[0].base_q
    doc = {"hand": hand.to_dict(), "base_pos": base_p.tolist(), "base_quat": base_q.tolist(),
           "tasks": per_task, "joints_per_finger": [int(f.dof) for f in hand.fingers],
           "cost": float(best.cost), "tracking_max": float(max(best.tracking)),
           "controllability_max": float(max(best.ratio)), "attempts": len(attempts),
           "rounds": int(best.round + 1)}
    (out / DESIGN_FILE).write_text(json.dumps(doc, indent=1) + "\n")
    return {k: v for k, v in doc.items() if k not in ("hand", "tasks")}


def _tracking(best: Any, a: int, b: int) -> list[float]:
    """Each finger's worst tracking error over the keyframes [a, b) where it is active."""
    from stages.lib.mechanism.problem import SynthesisState

    s = SynthesisState(best.model, best.x)
    m = best.model
    out = []
    for i in range(m.N):
        act = m.c[a:b, i] > 0.5
        err = np.linalg.norm(s.p[i][a:b] - m.targets[a:b, i], axis=1)
        out.append(float(err[act].max(initial=0.0)))
    return out


def read(design_dir: Path) -> dict[str, Any]:
    return json.loads((Path(design_dir) / DESIGN_FILE).read_text())
