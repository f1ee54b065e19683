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
from dataclasses import replace
from typing import Any

import numpy as np
from omegaconf import OmegaConf

from pipeline.errors import StageFailed
from pipeline.progress import Iterations
from stages.lib.floating_model.build import build_model
from stages.lib.floating_model.postprocess import postprocess
from stages.lib.floating_model.validity import check, force_bound, torque_bound
from stages.lib.geometry import so3
from stages.lib.hands.morphology import Hand
from stages.nodes import stage_nodes
from stages.lib.tasks.model import ObjectModel
from stages.whole_hand import plots
from stages.whole_hand.checks import (contact_modes, grip, joint_rates, rolling_check,
                                      sliding_steps, subframe_penetration, verdict)
from stages.whole_hand.problem import WholeHandModel, WholeHandState
from stages.lib.viz.hand_scene import write_scene
from stages.whole_hand.solve import (fixed_bodies, hand_checks, initial_q, plan_vector, solve,
                                     tip_axes, torque_map)

HAND_FILES = ("hand.urdf", "hand.xml", "morphology.json")
#: the share of each drive's torque limit that the grip to spare may take: the rest is the
#: controller's, to correct what the bench does otherwise than the plan
TORQUE_SHARE = 0.5


def load_hand(entry: Any) -> tuple[Hand, np.ndarray, np.ndarray]:
    d = json.loads(entry.file("morphology.json").read_text())
    return Hand.from_dict(d), np.asarray(d["base_pos"], float), np.asarray(d["base_quat"],
                                                                             float)


def finish(model: WholeHandModel, fm: Any, x_solved: np.ndarray, goals: dict,
           friction_margin: float = 1.0, normal_min: float = 0.0) -> tuple:
    """The forces of every frame re-solved exactly, in the object's friction cones and the
    fingertips' alike, the fingertips' within ``friction_margin`` of their cones where the
    frame allows (a contact that slides keeps its kinetic friction, on the cone's edge);
    then the plan's checks: (post-processing, x, state, figures, whether every bar holds,
    the bars missed)."""
    xf1, q, u = model.split(x_solved)
    s0 = WholeHandState(model, x_solved)
    margin = np.where(sliding_steps(s0), 1.0, float(friction_margin))
    post = postprocess(fm, xf1, force_bound(fm), torque_bound(fm), fallback=False,
                       second_axes=tip_axes(model, x_solved), friction_margin=margin,
                       normal_min=normal_min, torque_map=torque_map(s0),
                       tau_max=TORQUE_SHARE * model.hand.tau_max)
    x = model.join(post.x, q, u)
    valid = check(fm, post.x, goals["goal_pos"][-1], goals["goal_quat"][-1])
    s = WholeHandState(model, x)
    series: dict = {}
    hc, rates, pen, modes = hand_checks(s), joint_rates(s), subframe_penetration(s), \
        contact_modes(s, series)
    ok, why = verdict(valid, hc, rates, pen, modes, post.infeasible_frames)
    figures = {**hc, **valid, **rates, **pen, **modes, **rolling_check(s, series),
               **grip(s), "friction_margin": float(friction_margin),
               "friction_margin_short_frames": len(post.margin_short_frames)}
    return post, x, s, figures, series, ok, why


def run(ctx: Any) -> dict[str, Any]:
    t0 = time.perf_counter()
    task, obj_cfg, params, budget = stage_nodes(ctx, "whole_hand")
    fparams = OmegaConf.to_container(ctx.cfg.stage.floating, resolve=True)
    provider = ctx.inputs[str(ctx.cfg.hand.stage)]
    goals = ctx.inputs["motion"].arrays()
    plan = ctx.inputs["floating"].arrays()
    hand, base_p, base_q = load_hand(provider)
    keys = provider.arrays()
    obj = ObjectModel.from_config(obj_cfg)
    # the hand takes over where the fingers first touch: its fingertips, not the task's
    # points, are the first frame's contacts (a reference hand reaches a task contact only
    # approximately), so they are free here; the object's path stays held
    fm = build_model(task, obj, goals, fparams, hold_contacts=False)
    xf = plan_vector(fm, plan)
    Rb = so3.to_matrix(base_q)
    side = 1.0 if float(np.mean((plan["object_pos"] - base_p) @ Rb[:, 2])) >= 0 else -1.0
    model = WholeHandModel(fm, hand, Rb, base_p, keys["finger_of_contact"].astype(np.int64),
                           plan["contact_c"].copy(), eps=float(params["eps"]),
                           lam=float(params["lam"]),
                           obstacles=fixed_bodies(Rb, base_p, task.get("table"), side))
    its = max(1, int(round(float(params["iterations"]) * float(budget["iteration_scale"]))))
    grip_to_spare = (float(params["friction_margin"]), float(params["normal_min"]))
    bar = Iterations(ctx.log, bar=ctx.progress, every=25)

    def plan_from(x0: np.ndarray, label: str) -> tuple:
        """(solve result, *finish's, recoveries used): the plan solved from x0 and checked."""
        res = solve(model, x0, params, its, progress=lambda _, *a: bar.update(label, *a))
        out = finish(model, fm, res.x, goals, *grip_to_spare)
        ok = out[5]
        used: list[str] = []
        if not ok and res.status == "stalled" and res.iterations < its:
            # stalled short of a valid plan: the rest of the budget, without the stall rule
            more = solve(model, res.x,
                         {**params, "solver": {**params["solver"], "stall_window": 0}},
                         its - res.iterations,
                         progress=lambda _, *a: bar.update(f"{label}, without the stall rule",
                                                           *a))
            res = replace(more, iterations=res.iterations + more.iterations,
                          history=res.history + more.history[1:])
            out = finish(model, fm, res.x, goals, *grip_to_spare)
            used.append("without_stall_rule")
        return (res, *out, used)

    seed = int(ctx.cfg.seed)
    start = "frontal"
    x0 = model.join(*initial_q(model, xf, keys["keyframe_index"], keys["q"], seed))
    res, post, x, s, figures, series, ok, why, used = plan_from(x0, "whole hand")
    if not ok and any(f.dof > 3 for f in hand.fingers):
        # a redundant finger started at another point of its self-motion than the design's,
        # unchecked against the other fingers; the second start keeps every keyframe branch
        x1 = model.join(*initial_q(model, xf, keys["keyframe_index"], keys["q"], seed,
                                   keep_branch=True))
        if not np.array_equal(x1, x0):
            second = plan_from(x1, "whole hand, second start")
            if second[6]:  # its verdict
                res, post, x, s, figures, series, ok, why, more = second
                start = "keyframe_branch"
                used = ["keyframe_branch", *more]
    bar.close()
    fs = s.floating
    _, q, u = model.split(x)
    tips = np.stack([ck.p for ck in s.contacts], axis=1)
    tau = figures.pop("joint_torque")
    ctx.save_arrays(
        t=goals["t"], object_pos=fs.p, object_quat=fs.q, contact_pos_local=fs.r,
        contact_pos_world=fs.w, contact_normal_world=np.einsum("tab,tjb->tja", fs.Rm, fs.n_b),
        contact_force_world=fs.f, contact_c=fs.c, contact_is_environment=fm.is_env,
        q=q, finger_of_contact=model.finger_of_contact, fingertip_contact_world=tips,
        fingertip_offset_local=u, joint_torque=tau,
        residual_force=post.residual_force, residual_torque=post.residual_torque,
        goal_pos=goals["goal_pos"], goal_quat=goals["goal_quat"])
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
        "start": start,
        # what the plan kept took after the first solve fell short ("none": nothing more)
        "recovery": ", ".join(used) or "none",
        "frames": fm.T, "contacts": fm.N, "joints_total": hand.nq,
        "infeasible_frames": len(post.infeasible_frames), **figures,
        "seconds": time.perf_counter() - t0,
    }
    metrics["valid"] = bool(ok)
    metrics["converged"] = bool(res.converged)
    if not ok:
        metrics["status"] = "invalid"
        metrics["failed_checks"] = why
        raise StageFailed(f"whole-hand plan falls short: {why}", metrics)
    metrics["status"] = "ok"
    return metrics

