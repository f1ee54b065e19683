"""Stage ``contacts``: where the fingers first touch the object.

With ``task.contacts: auto`` it chooses ``task.n_contacts`` points on the surface at the
start pose that maximise the exact-cone epsilon, reachable from the palm's side and clear of
the table along the commanded path (the motion stage's), off the surface's edges and more
than two fingertip radii apart (multi-start over
surface samples, seeded; stages.lib.grasp_analysis.choice). With contacts given in the task it keeps them
and measures the same figures, so a hand-written grasp and a chosen one read alike.

The entry holds the contacts (object frame) that the floating and whole-hand stages start
from, ``contacts.json`` (the points as a ``task.contacts`` override, to pin a choice) and
``contacts.png``.
"""
from __future__ import annotations

import json
import time
from typing import Any

import numpy as np
from omegaconf import OmegaConf

from pipeline.errors import StageFailed
from stages.lib.grasp_analysis import placement
from stages.lib.grasp_analysis.choice import Grasp, Limits, choose, surface_samples
from stages.lib.tasks.model import ObjectModel
from stages.lib.viz.contacts import contacts_figure


def run(ctx: Any) -> dict[str, Any]:
    t0 = time.perf_counter()
    c = ctx.cfg
    task, obj, params, budget = (OmegaConf.to_container(n, resolve=True)
                                 for n in (c.task, c.object, c.stage.contacts,
                                           c.profile.contacts))
    shape = ObjectModel.from_config(obj).shape
    goals = ctx.inputs["motion"].arrays()
    path = (goals["goal_pos"], goals["goal_quat"])
    limits = Limits(float(params["approach_deg"]), float(params["tip_radius"]),
                    float(params["table_clearance"]), float(params["edge_margin"]))
    auto = task["contacts"] == "auto"
    placed = task["base"] == "auto"
    metrics: dict[str, Any] = {"source": "auto" if auto else "given",
                               "base_source": "chosen" if placed else "given"}
    if not auto and placed:  # the palm faces the given contacts
        given = np.asarray(task["contacts"], dtype=float).reshape(-1, 3)
        probe = Grasp.from_task({**task, "base": placement.candidates(task)[0][1]}, shape,
                                int(params["edges"]), path)
        side, task["base"] = placement.facing(task, probe.world(
            given, _unit(shape.project(given)[1]))[1])
        metrics["base_side"] = side
    if auto:
        sides = (placement.candidates(task) if placed else [("given", task["base"])])
        tried = []
        for side, base in sides:
            grasp = Grasp.from_task({**task, "base": base}, shape, int(params["edges"]), path)
            try:
                ch = choose(grasp, limits, int(task["n_contacts"]), int(budget["samples"]),
                            int(budget["starts"]), int(budget["rounds"]),
                            int(budget["candidates"]), int(c.seed),
                            exact_tol=float(params["exact_tol"]))
            except ValueError as err:
                if not placed:
                    raise StageFailed(f"no initial contacts: {err}",
                                      {"status": "failed", **metrics}) from err
                continue  # this side leaves no room: the next one
            tried.append((side, base, ch.epsilon, (ch, grasp)))
            if placed and ch.epsilon > 0.0:
                break
        if not tried:
            raise StageFailed("no initial contacts from any side of the object",
                              {"status": "failed", **metrics})
        side, task["base"], _, (ch, grasp) = tried[placement.first_closing(tried)]
        if placed:
            metrics.update(base_side=side, base_sides_tried=len(tried))
            ctx.log(f"palm {side} of the object (tried {', '.join(t[0] for t in tried)})")
        points, normals, samples, allowed = ch.points, ch.normals, ch.samples, ch.sample_allowed
        eps, eps_pyr = ch.epsilon, ch.epsilon_pyramid
        metrics.update(evaluations=ch.evaluations, starts=len(ch.start_scores),
                       start_score_spread=float(np.ptp(ch.start_scores)))
        ctx.log(f"{len(points)} contacts, epsilon {eps:.4f} ({ch.evaluations} evaluations)")
    else:
        grasp = Grasp.from_task(task, shape, int(params["edges"]), path)
        points = np.asarray(task["contacts"], dtype=float).reshape(-1, 3)
        normals = _unit(shape.project(points)[1])
        samples, sample_normals = surface_samples(shape, int(budget["samples"]))
        allowed = limits.allowed(grasp, samples, sample_normals)
    # the palm every later stage places the hand at (stages.nodes), chosen or given
    ctx.write_json("base.json", {"source": metrics["base_source"],
                                 "side": metrics.get("base_side", "given"),
                                 "base": task["base"]})
    pw, nw = grasp.world(points, normals)
    if not auto:
        eps = grasp.exact_epsilon(pw, nw, tol=float(params["exact_tol"]))
        eps_pyr = grasp.pyramid_epsilon(pw, nw)
    sw = grasp.world(samples, shape.project(samples)[1])[0]
    contact_allowed = limits.allowed(grasp, points, normals)
    ctx.save_arrays(contacts=points, normals=normals, contacts_world=pw, normals_world=nw,
                    samples=samples, sample_allowed=allowed, contact_allowed=contact_allowed)
    ctx.write_json("contacts.json", {
        "source": metrics["source"], "epsilon": eps, "contacts": points.tolist(),
        "override": "task.contacts=" + json.dumps(np.round(points, 6).tolist(),
                                                  separators=(",", ":"))})
    contacts_figure(ctx.path("contacts.png"), sw, allowed, pw, nw, grasp.pos,
                    grasp.towards_palm,
                    f"{task['name']}: {metrics['source']} contacts, epsilon {eps:.4f}")
    metrics.update(limits.report(grasp, points, normals))
    allowed_n = int(contact_allowed.sum())
    # chosen contacts always are; given ones are measured against the same limits
    within = allowed_n == len(points) and metrics["separation_min"] > 2.0 * limits.tip_radius
    metrics.update(n_contacts=len(points), epsilon=float(eps), epsilon_pyramid=float(eps_pyr),
                   force_closure=bool(eps > 0.0), within_limits=bool(within),
                   contacts_allowed=allowed_n,
                   samples=len(samples), samples_allowed=int(allowed.sum()),
                   seconds=time.perf_counter() - t0, status="ok", converged=True)
    refusal = without_closure(task, metrics, limits)
    if refusal:
        metrics["status"] = "failed"
        raise StageFailed(refusal, metrics)
    return metrics


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def without_closure(task: dict, metrics: dict, limits: Limits) -> str | None:
    """The sentence that refuses a grasp without force closure where gravity acts and
    nothing else (a table) holds the object: no plan could keep it in the hand, so nothing
    downstream is tried. None where the grasp may go on."""
    if metrics["force_closure"] or not task.get("gravity", True) or task.get("table"):
        return None
    head = (f"no force closure (epsilon 0) with {metrics['n_contacts']} contacts, and gravity "
            "acts with no table under the object: ")
    if metrics["source"] == "auto":
        return head + ("no grasp within the limits resists every wrench; widen them: place "
                       "the palm where it faces more of the object (task.base) or allow "
                       "steeper approaches (stage.contacts.approach_deg, now "
                       f"{limits.approach_deg:g})")
    return head + ("give contacts that surround the object (task.contacts) or let the stage "
                   "choose them (task.contacts: auto)")
