"""Stage ``whole_hand``: the whole-hand optimisation of 000 ("Step 3").

The hand (from ``synthesis`` or ``reference_hand``, whichever the DAG config names) is fixed;
the floating plan is re-optimised together with the joint trajectories and the fingertip
contact points, so that the motion fits the mechanism that will execute it. Then the forces
of every frame are re-solved exactly (the floating post-processing) and the plan is checked
with the fingertips as the contacts.
"""
from __future__ import annotations

import json
import shutil
import time
from typing import Any

import numpy as np
from omegaconf import OmegaConf

from pipeline.errors import StageFailed
from pipeline.progress import Iterations
from stages.lib.hands.morphology import Hand
from stages.lib.tasks.model import ObjectModel
from stages.lib.viz.hand_scene import write_scene
from stages.lib.whole_hand_model.plan import plan, whole_hand_model
from stages.nodes import stage_nodes
from stages.whole_hand import plots

HAND_FILES = ("hand.urdf", "hand.xml", "morphology.json")


def load_hand(entry: Any) -> tuple[Hand, np.ndarray, np.ndarray]:
    d = json.loads(entry.file("morphology.json").read_text())
    return Hand.from_dict(d), np.asarray(d["base_pos"], float), np.asarray(d["base_quat"],
                                                                             float)


def run(ctx: Any) -> dict[str, Any]:
    t0 = time.perf_counter()
    task, obj_cfg, params, budget = stage_nodes(ctx, "whole_hand")
    fparams = OmegaConf.to_container(ctx.cfg.stage.floating, resolve=True)
    provider = ctx.inputs[str(ctx.cfg.hand.stage)]
    goals = ctx.inputs["motion"].arrays()
    floating_plan = ctx.inputs["floating"].arrays()
    hand, base_p, base_q = load_hand(provider)
    keys = provider.arrays()
    obj = ObjectModel.from_config(obj_cfg)
    model, xf = whole_hand_model(task, obj, goals, fparams, params, hand, base_p, base_q,
                                 keys["finger_of_contact"], floating_plan)
    fm = model.floating
    its = max(1, int(round(float(params["iterations"]) * float(budget["iteration_scale"]))))
    bar = Iterations(ctx.log, bar=ctx.progress, every=25)
    out = plan(model, xf, goals, params, its, keys["keyframe_index"], keys["q"],
               int(ctx.cfg.seed), progress=bar.update)
    bar.close()
    res, post, s, figures, series = out.res, out.post, out.state, out.figures, out.series
    fs = s.floating
    arrays = out.arrays(goals)
    q, tau = arrays["q"], figures.pop("joint_torque")
    ctx.save_arrays(**arrays)
    for name in HAND_FILES:
        shutil.copyfile(provider.file(name), ctx.path(name))
    ctx.meta.update(mass=fm.mass, inertia=fm.inertia.tolist(), mu=float(task["mu"]),
                    gravity=fm.gravity.tolist(), contact_mu=fm.mu.tolist(),
                    table_height=fm.table_height if task.get("table") else None,
                    base_pos=base_p.tolist(),
                    base_quat=base_q.tolist(), hand=hand.name,
                    infeasible_frames=post.infeasible_frames)
    title = f"{task['name']} ({hand.name} hand)"
    t = goals["t"]
    plots.joint_trajectories(ctx.path("joints.png"), t, q, hand.q_min, hand.q_max, tau,
                             hand.tau_max, title)
    plots.forces_and_slip(ctx.path("forces_slip.png"), t, fs.f, fs.c, series["rolling"],
                          series["sliding"], title)
    plots.rolling_check(ctx.path("rolling.png"), t, q, series["q_rolled"], hand, title)
    fmax = float(np.abs(fs.f).max(initial=0.0))
    write_scene(ctx.path("scene.mcap"), hand, q, t, fm.shape, fs.p, fs.q, fs.w, fs.f, fs.c,
                base_p, base_q, 0.5 * fm.shape.bounding_radius() / max(fmax, 1e-9),
                qd=np.gradient(q, t, axis=0), tau=tau)
    metrics: dict[str, Any] = {
        "iterations": res.iterations, "solver_status": res.status, "cost": float(res.cost),
        "start": out.start,
        # what the plan kept took after the first solve fell short ("none": nothing more)
        "recovery": ", ".join(out.used) or "none",
        "frames": fm.T, "contacts": fm.N, "joints_total": hand.nq,
        "infeasible_frames": len(post.infeasible_frames), **figures,
        "seconds": time.perf_counter() - t0,
    }
    ok, why = out.ok, out.why
    metrics["valid"] = bool(ok)
    metrics["converged"] = bool(res.converged)
    if not ok:
        metrics["status"] = "invalid"
        metrics["failed_checks"] = why
        raise StageFailed(f"whole-hand plan falls short: {why}", metrics)
    metrics["status"] = "ok"
    return metrics

