"""Stage ``robustness`` (``pipeline=robust``): the whole-hand plan simulated under every
draw of the held-out perturbation set (the ``robustness`` config group: object mass and
friction, start pose, fingertip radius and link lengths, torque noise) with
``stage.simulate``'s controller, which is set up on the nominal model and not told.

Reports the success rate (DESIGN 11's success per run), percentiles of the largest position
and orientation errors, how many runs failed of each cause, and a figure of every run's
error against each perturbation axis. The runs go to Dask (stages.lib.physics.evaluate). A low
success rate is a finding, not a failed stage.
"""
from __future__ import annotations

import time
from typing import Any

from omegaconf import OmegaConf

from stages.lib.hands.morphology import Hand
from stages.lib.physics import robust
from stages.lib.physics.evaluate import trials
from stages.lib.physics.loop import MAX_POS_TOL, MAX_ROT_TOL_DEG
from stages.lib.physics.perturb import AXES, n_links
from stages.lib.physics.trial import Setup
from stages.lib.viz.robustness import success_by_axis


def run(ctx: Any) -> dict[str, Any]:
    t0 = time.perf_counter()
    c = ctx.cfg
    task, obj, params, cfg = (OmegaConf.to_container(n, resolve=True)
                              for n in (c.task, c.object, c.stage.simulate, c.robustness))
    setup = Setup.from_entry(task, obj, params, ctx.inputs["whole_hand"])
    ps = robust.perturbation_set(cfg, n_links(Hand.from_dict(setup.hand)))
    with trials(setup, ctx.dask) as evaluate:
        ctx.log(f"{len(ps)} perturbed runs {evaluate.where}")
        outs = evaluate([params] * len(ps), ps)
    arrays = robust.arrays(outs, ps)
    ctx.save_arrays(**arrays)
    ctx.meta.update(axes=list(AXES), controller=params["controller"])
    ctx.write_json("runs.json", robust.runs_record(outs, ps))
    success_by_axis(ctx.path("robustness.png"), {"nominal settings": arrays},
                    f"{task['name']} ({params['controller']})", (MAX_POS_TOL, MAX_ROT_TOL_DEG))
    return {**robust.summary(outs), "controller": params["controller"],
            "seconds": time.perf_counter() - t0, "status": "ok"}
