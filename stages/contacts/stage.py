"""Stage ``contacts``: where the fingers first touch the object.

With ``task.contacts: auto`` it chooses ``task.n_contacts`` points on the surface at the
start pose that maximise the exact-cone epsilon, reachable from the palm's side and clear of
the table along the commanded path (the motion stage's), off the surface's edges and more
than two fingertip radii apart (multi-start over
surface samples, seeded; stages.grasp.choice). With contacts given in the task it keeps them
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
from stages.grasp.choice import Grasp, Limits, choose, surface_samples
from stages.tasks.model import ObjectModel
from stages.viz.contacts import contacts_figure


def run(ctx: Any) -> dict[str, Any]:
    t0 = time.perf_counter()
    c = ctx.cfg
    task, obj, params, budget = (OmegaConf.to_container(n, resolve=True)
                                 for n in (c.task, c.object, c.stage.contacts,
                                           c.profile.contacts))
    shape = ObjectModel.from_config(obj).shape
    goals = ctx.inputs["motion"].arrays()
    grasp = Grasp.from_task(task, shape, int(params["edges"]),
                            (goals["goal_pos"], goals["goal_quat"]))
    limits = Limits(float(params["approach_deg"]), float(params["tip_radius"]),
                    float(params["table_clearance"]), float(params["edge_margin"]))
    auto = task["contacts"] == "auto"
    metrics: dict[str, Any] = {"source": "auto" if auto else "given"}
    if auto:
        try:
            ch = choose(grasp, limits, int(task["n_contacts"]), int(budget["samples"]),
                        int(budget["starts"]), int(budget["rounds"]),
                        int(budget["candidates"]), int(c.seed),
                        exact_tol=float(params["exact_tol"]))
        except ValueError as err:
            raise StageFailed(f"no initial contacts: {err}", {"status": "failed", **metrics}
                              ) from err
        points, normals, samples, allowed = ch.points, ch.normals, ch.samples, ch.sample_allowed
        eps, eps_pyr = ch.epsilon, ch.epsilon_pyramid
        metrics.update(evaluations=ch.evaluations, starts=len(ch.start_scores),
                       start_score_spread=float(np.ptp(ch.start_scores)))
        ctx.log(f"{len(points)} contacts, epsilon {eps:.4f} ({ch.evaluations} evaluations)")
    else:
        points = np.asarray(task["contacts"], dtype=float).reshape(-1, 3)
        normals = shape.project(points)[1]
        normals = normals / np.linalg.norm(normals, axis=1, keepdims=True)
        samples, sample_normals = surface_samples(shape, int(budget["samples"]))
        allowed = limits.allowed(grasp, samples, sample_normals)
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
    return metrics
