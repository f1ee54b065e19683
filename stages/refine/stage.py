"""Stage ``refine`` (``pipeline=robust``): CMA-ES over the controller's settings that
maximises simulated success, and keeps tracking errors small, over perturbed runs.

The vector is ``stage.refine.parameters`` (settings under ``stage.simulate``: PD gains,
damping, the grasp's squeeze, the object-pose feedback), each mapped onto [0, 1] within its
range; CMA-ES (Hansen's ``cma``) starts at the nominal settings with a step of
``sigma0`` of every range. Each candidate runs on the same ``profile.refine.samples``
training draws (common draws make candidates comparable); its cost is the failure rate plus
``error_weight`` times the mean capped error (stages.lib.physics.robust.cost). One generation's
candidates times draws are one batch of Dask tasks (stages.lib.physics.evaluate).

The best settings seen (the nominal ones unless a candidate beats them on the training
draws) are then judged on the held-out set of the ``robustness`` stage, whose runs with the
nominal settings are the "before". Seeded (``stage.refine.seed``), so a rerun gives the same
result, and cached like every stage. The hand and the plan are not changed: the entry
carries the hand files it was tuned for, the refined settings (``refined.yaml``, also as
overrides), the search history and before/after figures.
"""
from __future__ import annotations

import shutil
import time
from typing import Any

import numpy as np
from omegaconf import OmegaConf

from stages.lib.hands.morphology import Hand
from stages.lib.physics import robust
from stages.lib.physics.evaluate import trials
from stages.lib.physics.loop import MAX_POS_TOL, MAX_ROT_TOL_DEG
from stages.lib.physics.perturb import n_links
from stages.lib.physics.search_space import Space
from stages.lib.physics.trial import Setup
from stages.lib.viz.robustness import search_history, success_by_axis

#: the hand's files the entry carries, from the whole-hand entry
HAND_FILES = ("hand.urdf", "hand.xml", "morphology.json")


def _cma(x0: np.ndarray, sigma0: float, popsize: int, seed: int) -> Any:
    import cma

    # verbosity off: cma writes its log files (outcmaes/) into the working directory
    # otherwise; its seed 0 would mean "from the clock", hence the offset
    return cma.CMAEvolutionStrategy(list(x0), sigma0, {
        "seed": int(seed) + 1, "popsize": int(popsize), "bounds": [0.0, 1.0],
        "verbose": -9, "verb_log": 0, "verb_disp": 0, "tolfun": 0.0, "tolx": 1e-9})


class OwnStream:
    """cma samples from numpy's global RNG (seeded by its ``seed`` option). Another job in the
    same worker process (the worker secedes while the batch runs) may draw from or reseed that
    RNG between two generations; each ``with`` block here restores this search's own state
    first and keeps it after, so the search's numbers do not depend on what else ran."""

    def __init__(self) -> None:
        self.state = np.random.get_state()

    def __enter__(self) -> None:
        self.saved = np.random.get_state()
        np.random.set_state(self.state)

    def __exit__(self, *exc: object) -> None:
        self.state = np.random.get_state()
        np.random.set_state(self.saved)


def run(ctx: Any) -> dict[str, Any]:
    t0 = time.perf_counter()
    c = ctx.cfg
    task, obj, params, search, rb, budget = (
        OmegaConf.to_container(n, resolve=True)
        for n in (c.task, c.object, c.stage.simulate, c.stage.refine, c.robustness,
                  c.profile.refine))
    entry = ctx.inputs["whole_hand"]
    setup = Setup.from_entry(task, obj, params, entry)
    links = n_links(Hand.from_dict(setup.hand))
    train = robust.perturbation_set(rb, links, robust.TRAINING, n=int(budget["samples"]))
    held = robust.perturbation_set(rb, links)
    before = ctx.inputs["robustness"]
    space = Space(search["parameters"])
    x0 = space.unit(params)
    weight = float(search["error_weight"])
    es = _cma(x0, float(search["sigma0"]), int(budget["popsize"]), int(search["seed"]))
    stream = OwnStream()  # right after the seeding: the search's stream from here on
    gens, xs, costs, rates = [], [], [], []
    n_train = len(train)
    with trials(setup, ctx.dask) as evaluate:
        ctx.log(f"{budget['generations']} generations of {budget['popsize']} candidates on "
                f"{n_train} draws, {evaluate.where}")
        cost_nominal = rate_nominal = None
        for g in range(int(budget["generations"])):
            with stream:
                X = [np.asarray(x, float) for x in es.ask()]
            batch = X if g else [x0] + X  # the nominal settings run with the first batch
            settings = [space.settings(params, x) for x in batch for _ in range(n_train)]
            outs = evaluate(settings, train * len(batch))
            per = [outs[i * n_train:(i + 1) * n_train] for i in range(len(batch))]
            if not g:
                cost_nominal = robust.cost(per[0], weight)
                rate_nominal = robust.summary(per[0])["success_rate"]
                per = per[1:]
            f = [robust.cost(o, weight) for o in per]
            with stream:
                es.tell(X, f)
            gens += [g] * len(X)
            xs += X
            costs += f
            rates += [robust.summary(o)["success_rate"] for o in per]
            ctx.log(f"generation {g + 1}/{budget['generations']}: best cost {min(f):.3f} "
                    f"(nominal {cost_nominal:.3f}), {len(outs)} runs")
        costs_a = np.asarray(costs)
        k = int(np.argmin(costs_a))
        improved = bool(costs_a[k] < cost_nominal)
        x_best = xs[k] if improved else x0
        best = space.settings(params, x_best)
        after = evaluate([best] * len(held), held)
    a_after = robust.arrays(after, held)
    a_before = before.arrays()
    values = np.array([space.values(x) for x in xs])
    ctx.save_arrays(generation=np.asarray(gens), x=np.asarray(xs), values=values,
                    cost=costs_a, training_success=np.asarray(rates),
                    x_nominal=x0, x_best=np.asarray(x_best),
                    **{f"after_{k}": v for k, v in a_after.items()})
    ctx.meta.update(parameters=space.names, training_draws=n_train,
                    held_out_draws=len(held))
    refined = {p: float(v) for p, v in zip(space.names, space.values(x_best))}
    _write_settings(ctx, task["name"], refined, improved)
    for name in HAND_FILES:
        if entry.file(name).is_file():
            shutil.copy2(entry.file(name), ctx.path(name))
    title = f"{task['name']} ({params['controller']})"
    search_history(ctx.path("history.png"), np.asarray(gens), costs_a, cost_nominal, title)
    success_by_axis(ctx.path("before_after.png"),
                    {"before (nominal settings)": a_before, "after (refined)": a_after},
                    f"{title}, held-out draws", (MAX_POS_TOL, MAX_ROT_TOL_DEG))
    s_before = float(np.mean(a_before["success"]))
    s_after = float(np.mean(a_after["success"]))
    return {
        "success_before": s_before, "success_after": s_after,
        "success_gain_pp": 100.0 * (s_after - s_before),
        "cost_nominal": float(cost_nominal), "cost_best": float(min(costs_a[k], cost_nominal)),
        "training_success_nominal": float(rate_nominal),
        "training_success_best": float(rates[k]) if improved else float(rate_nominal),
        "improved": improved, "evaluations": len(xs) + 1,
        "runs": (len(xs) + 1) * n_train + len(held),
        **{f"refined.{p}": v for p, v in refined.items()},
        **robust.summary(after, prefix="after_"),
        "seconds": time.perf_counter() - t0, "status": "ok"}


def _write_settings(ctx: Any, task: str, refined: dict[str, float], improved: bool) -> None:
    """refined.yaml: the settings as a stage.simulate node, and as command-line overrides."""
    node: dict[str, Any] = {}
    for path, v in refined.items():
        *parents, last = path.split(".")
        d = node
        for p in parents:
            d = d.setdefault(p, {})
        d[last] = v
    overrides = " ".join(f"stage.simulate.{p}={v:.6g}" for p, v in refined.items())
    head = ("# stage.simulate settings CMA-ES found for this hand and plan"
            if improved else "# no candidate beat the nominal settings; these are they")
    ctx.path("refined.yaml").write_text(
        f"{head} ({task}). As overrides:\n#   python -m pipeline task={task} {overrides}\n"
        + OmegaConf.to_yaml(OmegaConf.create(node)))
