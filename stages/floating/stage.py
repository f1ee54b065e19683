"""Stage ``floating``: the floating-contact plan of 000 ("Step 1").

From the goal path of the ``motion`` stage and the task's initial contacts, optimise the
object motion, contact points, forces and contact invariants (sparse Levenberg-Marquardt with
a continuation schedule), then post-process (snap c, put contacts on the surface, per-frame
conic force solve) and check the plan's validity.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from pipeline.errors import StageFailed
from pipeline.progress import Iterations
from stages.lib.floating_model.build import build_model
from stages.lib.floating_model.postprocess import postprocess
from stages.lib.floating_model.problem import FloatingState
from stages.lib.floating_model.executability import executability, failures
from stages.lib.floating_model.validity import check, exact_force_bound, exact_torque_bound
from stages.floating import plots
from stages.floating.scene import write_scene
from stages.floating.solve import initial_guess, solve
from stages.nodes import stage_nodes
from stages.lib.tasks.model import ObjectModel


@dataclass
class Attempt:
    """One solve of the floating problem from the initial guess, post-processed and checked."""
    name: str
    model: Any
    cont: Any
    post: Any
    valid: dict
    raw: dict
    exe: dict

    @property
    def ok(self) -> bool:
        return bool(self.valid["valid"] and self.exe["valid_path"]
                    and self.exe["valid_contact_motion"] and self.exe["valid_table"])

    def shortfall(self) -> str:
        failed = [k for k in ("valid_balance", "valid_contacts", "valid_goal")
                  if not self.valid[k]]
        why = ([f"{', '.join(failed)} (frames that cannot be balanced: "
                f"{self.post.infeasible_frames[:10]})"] if failed else []) + failures(self.exe)
        return "; ".join(why)


def recovery_params(params: dict, recovery: dict) -> dict:
    """The stage's parameters as one recovery changes them (its schedule, its weight factors)."""
    weights = dict(params["weights"])
    for term, factor in (recovery.get("weight_factors") or {}).items():
        weights[term] = float(weights.get(term, 0.0)) * float(factor)
    return {**params, "weights": weights,
            "schedule": recovery.get("schedule") or params["schedule"]}


def attempt(name: str, task: dict, obj: ObjectModel, goals: dict, params: dict, seed: int,
            budget: dict, progress: Any) -> Attempt:
    model = build_model(task, obj, goals, params)  # afresh: a solve re-centres its model
    contacts = np.asarray(task["contacts"], dtype=float).reshape(-1, 3)
    env = np.asarray(task.get("environment_contacts") or [], dtype=float).reshape(-1, 3)
    x0 = initial_guess(model, goals, contacts, env, float(params["squeeze"]))
    cont = solve(model, x0, params, seed, float(budget.get("iteration_scale", 1.0)),
                 progress=progress)
    post = postprocess(model, cont.x, exact_force_bound(model), exact_torque_bound(model),
                       float(params["c_keep"]))
    final_pos, final_quat = goals["goal_pos"][-1], goals["goal_quat"][-1]
    valid = check(model, post.x, final_pos, final_quat, exact=True)
    raw = check(model, cont.x, final_pos, final_quat)
    exe = executability(model, post.x, goals["goal_pos"], goals["goal_quat"],
                        goals["goal_mask"])
    return Attempt(name, model, cont, post, valid, raw, exe)


def run(ctx: Any) -> dict[str, Any]:
    task, obj_cfg, params, budget = stage_nodes(ctx, "floating")
    goals = ctx.inputs["motion"].arrays()
    obj = ObjectModel.from_config(obj_cfg)
    seed = int(ctx.cfg.seed)
    bar = Iterations(ctx.log, bar=ctx.progress)
    first = attempt("none", task, obj, goals, params, seed, budget, bar.update)
    kept, last, tried = first, first, []
    for rec in params.get("recoveries") or []:
        if kept.ok:
            break
        bar.close()  # the attempt's last phase reported before the recovery is named
        ctx.log(f"plan falls short ({last.shortfall()}); recovery {rec['name']}")
        label = f"recovery {rec['name']}"
        nxt = attempt(str(rec["name"]), task, obj, goals, recovery_params(params, rec),
                      seed + int(rec.get("seed_offset", 0)), budget,
                      lambda step, *a, _l=label: bar.update(f"{_l}, {step}", *a))
        last = nxt
        tried.append({"name": nxt.name, "valid": nxt.ok,
                      "shortfall": "" if nxt.ok else nxt.shortfall()})
        if nxt.ok:
            kept = nxt
    bar.close()
    # a plan that falls short after every recovery is shown as the first attempt made it
    model, cont, post, valid, raw, exe = (kept.model, kept.cont, kept.post, kept.valid,
                                          kept.raw, kept.exe)

    s = FloatingState(model, post.x)
    labels = [f"finger {j}" for j in range(model.n_hand)] + [f"table {j}"
                                                            for j in range(model.n_env)]
    normal_world = np.einsum("tab,tjb->tja", s.Rm, s.n_b)
    ctx.save_arrays(
        t=goals["t"], object_pos=s.p, object_quat=s.q, contact_pos_local=s.r,
        contact_pos_world=s.w, contact_normal_world=normal_world, contact_force_world=s.f,
        contact_c=s.c, contact_is_environment=model.is_env,
        goal_pos=goals["goal_pos"], goal_quat=goals["goal_quat"],
        residual_force=post.residual_force, residual_torque=post.residual_torque,
        object_acc_world=s.acc, object_omega_body=s.omega, object_omega_dot_body=s.omega_dot)
    ctx.meta.update(mass=model.mass, inertia=model.inertia.tolist(), mu=float(task["mu"]),
                    gravity=model.gravity.tolist(), contact_mu=model.mu.tolist(),
                    table_height=model.table_height if task.get("table") else None,
                    shape=obj.shape.describe(), infeasible_frames=post.infeasible_frames,
                    continuation=cont.steps, recovery=kept.name,
                    first_attempt="" if first.ok else first.shortfall(), recoveries=tried)
    title = str(task["name"])
    t = goals["t"]
    gmask = goals["goal_mask"]
    plots.object_path(ctx.path("object_path.png"), t, s.p, s.q, t[gmask],
                      goals["goal_pos"][gmask], goals["goal_quat"][gmask], title)
    plots.contact_forces(ctx.path("contact_forces.png"), t, s.f, s.c, labels, title)
    plots.contact_schedule(ctx.path("contact_schedule.png"), t, s.c, labels, title)
    write_scene(ctx.path("scene.mcap"), model, s, t, task.get("table"), goals)

    metrics: dict[str, Any] = {
        "iterations": cont.iterations, "solver_status": cont.status,
        "solve_seconds": cont.seconds, "frames": model.T, "contacts": model.N,
        "infeasible_frames": len(post.infeasible_frames),
        "raw_ne_force_max": raw["ne_force_max"], "raw_friction_ratio_max":
            raw["friction_ratio_max"], "raw_surface_distance_max": raw["surface_distance_max"],
    }
    metrics.update({f"cost_{k}": v for k, v in cont.costs.items()})
    metrics.update(valid)
    metrics.update(exe)
    metrics["valid"] = kept.ok
    metrics["converged"] = bool(cont.converged)
    metrics["recovery"] = kept.name
    metrics["recoveries_tried"] = len(tried)
    if not kept.ok:
        metrics["status"] = "invalid"
        names = ", ".join(r["name"] for r in tried)
        raise StageFailed("plan invalid: " + kept.shortfall()
                          + (f" (recoveries tried, each short too: {names})" if tried else ""),
                          metrics)
    metrics["status"] = "ok"
    return metrics
