"""Stage ``refine`` (``pipeline=robust``): CMA-ES over the controller's settings, and the
mechanism's, that maximises simulated success, and keeps tracking errors small, over
perturbed runs (000's final step before fabrication).

The vector is ``stage.refine.parameters`` (settings under ``stage.simulate``: PD gains,
damping, the grasp's squeeze, the object-pose feedback), each mapped onto [0, 1] within its
range, and with ``stage.refine.hand`` the hand's link lengths, finger bases, joint axes and
fingertip radii within their bounds (stages.lib.hands.variation); CMA-ES (Hansen's ``cma``)
starts at the nominal settings and the designed hand with a step of ``sigma0`` of every
range. Each candidate hand gets the designed plan re-fitted to it (the whole-hand solve,
warm from the plan); a candidate whose re-fitted plan misses a bar fails. Each candidate
runs on the same ``profile.refine.samples`` training draws (common draws make candidates
comparable); its cost is the failure rate plus ``error_weight`` times the mean capped error
(stages.lib.physics.robust.cost). One generation's re-fits, then its candidates times draws,
are batches of Dask tasks (stages.lib.physics.evaluate).

The best candidate seen is kept if it beats the nominal settings and hand on the training
draws and again on as many validation draws (another stream: the winner of many candidates
on the same few draws is partly those draws' luck); it is then judged on the held-out set of
the ``robustness`` stage, whose runs with the nominal settings are the "before". Seeded
(``stage.refine.seed``), so a rerun gives the same result, and cached like every stage. The
entry carries the refined hand's files and the plan it executes (``plan.npz``), the refined
settings (``refined.yaml``, also as overrides), the search history and before/after figures.
"""
from __future__ import annotations

import shutil
import time
from typing import Any

import numpy as np
from omegaconf import OmegaConf

from pipeline.artifacts import save_arrays
from stages.lib.hands import export
from stages.lib.hands.morphology import Hand
from stages.lib.hands.variation import Bounds, HandSpace
from stages.lib.physics import robust
from stages.lib.physics.candidates import refit_setup
from stages.lib.physics.evaluate import trial_with, trials
from stages.lib.physics.loop import MAX_POS_TOL, MAX_ROT_TOL_DEG
from stages.lib.physics.perturb import n_links
from stages.lib.physics.search_space import Space
from stages.lib.physics.trial import Setup
from stages.lib.viz.robustness import search_history, success_by_axis
from stages.nodes import stage_nodes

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
    # the task with the contacts the contacts stage chose (a re-fit builds the plan's model
    # from them, and a task may say contacts: auto)
    task, obj, search, budget = stage_nodes(ctx, "refine")
    params, rb = (OmegaConf.to_container(n, resolve=True) for n in (c.stage.simulate,
                                                                   c.robustness))
    entry = ctx.inputs["whole_hand"]
    setup = Setup.from_entry(task, obj, params, entry)
    hand = Hand.from_dict(setup.hand)
    links = n_links(hand)
    train = robust.perturbation_set(rb, links, robust.TRAINING, n=int(budget["samples"]))
    val = robust.perturbation_set(rb, links, robust.VALIDATION, n=int(budget["samples"]))
    held = robust.perturbation_set(rb, links)
    before = ctx.inputs["robustness"]
    space = Space(search["parameters"])
    mech = Mechanism.from_config(ctx, search.get("hand"), hand, setup)
    nc = len(space.names)
    x0 = np.concatenate([space.unit(params), mech.space.nominal() if mech else []])
    weight = float(search["error_weight"])
    # a candidate whose re-fitted plan misses a bar fails every draw, with the largest error
    fail_cost = robust.cost([{"success": False, "position_error_max": np.inf,
                              "orientation_error_max_deg": np.inf}], weight)
    es = _cma(x0, float(search["sigma0"]), int(budget["popsize"]), int(search["seed"]))
    stream = OwnStream()  # right after the seeding: the search's stream from here on
    gens, xs, costs, rates, invalid = [], [], [], [], []
    n_train = len(train)
    kept: dict[int, Setup] = {}  # the setups of the candidates searched, by index in xs
    with trials(setup, ctx.dask) as evaluate:
        ctx.log(f"{budget['generations']} generations of {budget['popsize']} candidates on "
                f"{n_train} draws{' (the hand too, each plan re-fitted)' if mech else ''}, "
                f"{evaluate.where}")
        cost_nominal = rate_nominal = None
        for g in range(int(budget["generations"])):
            with stream:
                X = [np.asarray(x, float) for x in es.ask()]
            batch = X if g else [x0] + X  # the nominal settings run with the first batch
            setups, why = mech.setups(evaluate, [x[nc:] for x in batch]) if mech else (
                [setup] * len(batch), [""] * len(batch))
            runs = [i for i, s in enumerate(setups) if s is not None]
            outs = evaluate.map(trial_with, [(setups[i], space.settings(params, batch[i][:nc]), p)
                                            for i in runs for p in train])
            per: list[list[dict] | None] = [None] * len(batch)
            for n, i in enumerate(runs):
                per[i] = outs[n * n_train:(n + 1) * n_train]
            if not g:
                cost_nominal = robust.cost(per[0], weight)
                rate_nominal = robust.summary(per[0])["success_rate"]
                per, setups, why = per[1:], setups[1:], why[1:]
            f = [fail_cost if o is None else robust.cost(o, weight) for o in per]
            with stream:
                es.tell(X, f)
            for x, s in zip(X, setups):
                if s is not None and s is not setup:
                    kept[len(xs)] = s
                xs.append(x)
            gens += [g] * len(X)
            costs += f
            rates += [0.0 if o is None else robust.summary(o)["success_rate"] for o in per]
            invalid += [bool(w) for w in why]
            bad = sum(bool(w) for w in why)
            ctx.log(f"generation {g + 1}/{budget['generations']}: best cost {min(f):.3f} "
                    f"(nominal {cost_nominal:.3f}), {len(outs)} runs"
                    + (f", {bad} re-fitted plans invalid" if bad else ""))
        costs_a = np.asarray(costs)
        k = int(np.argmin(costs_a))
        improved = bool(costs_a[k] < cost_nominal)
        # the best of many candidates on the same few draws is partly the luck of those
        # draws: it is kept only if it beats the nominal settings on draws it was not chosen
        # on too (the validation stream)
        val_best = val_nominal = None
        if improved:
            check = evaluate.map(trial_with, [
                *((kept.get(k, setup), space.settings(params, xs[k][:nc]), p) for p in val),
                *((setup, dict(params), p) for p in val)])
            val_best = robust.cost(check[:len(val)], weight)
            val_nominal = robust.cost(check[len(val):], weight)
            improved = val_best < val_nominal
        x_best = xs[k] if improved else x0
        best_setup = kept.get(k, setup) if improved else setup
        best = space.settings(params, x_best[:nc])
        after = evaluate.map(trial_with, [(best_setup, best, p) for p in held])
    a_after = robust.arrays(after, held)
    a_before = before.arrays()
    X_all = np.asarray(xs)
    values = np.array([space.values(x[:nc]) for x in xs])
    extra = {} if not mech else {
        "hand_offsets": np.array([mech.space.offsets(x[nc:]) for x in xs]),
        "refit_invalid": np.asarray(invalid, bool)}
    ctx.save_arrays(generation=np.asarray(gens), x=X_all, values=values,
                    cost=costs_a, training_success=np.asarray(rates),
                    x_nominal=x0, x_best=np.asarray(x_best), **extra,
                    **{f"after_{k}": v for k, v in a_after.items()})
    ctx.meta.update(parameters=space.names, training_draws=n_train,
                    held_out_draws=len(held),
                    hand_parameters=mech.space.names if mech else [])
    refined = {p: float(v) for p, v in zip(space.names, space.values(x_best[:nc]))}
    _write_settings(ctx, task["name"], refined, improved)
    hand_changed = best_setup is not setup
    if hand_changed:
        mech.write_hand(ctx, best_setup, x_best[nc:])
    else:
        for name in HAND_FILES:
            if entry.file(name).is_file():
                shutil.copy2(entry.file(name), ctx.path(name))
    save_arrays(ctx.path("plan.npz"), best_setup.plan)
    title = f"{task['name']} ({params['controller']}{', hand too' if mech else ''})"
    search_history(ctx.path("history.png"), np.asarray(gens), costs_a, cost_nominal, title)
    success_by_axis(ctx.path("before_after.png"),
                    {"before (nominal settings)": a_before, "after (refined)": a_after},
                    f"{title}, held-out draws", (MAX_POS_TOL, MAX_ROT_TOL_DEG))
    s_before = float(np.mean(a_before["success"]))
    s_after = float(np.mean(a_after["success"]))
    hand_figures = {} if not mech else {
        "hand_changed": hand_changed, "refits_invalid": int(sum(invalid)),
        **mech.change_figures(x_best[nc:] if hand_changed else mech.space.nominal())}
    return {
        "success_before": s_before, "success_after": s_after,
        "success_gain_pp": 100.0 * (s_after - s_before),
        "cost_nominal": float(cost_nominal), "cost_best": float(min(costs_a[k], cost_nominal)),
        "training_success_nominal": float(rate_nominal),
        "training_success_best": float(rates[k]) if improved else float(rate_nominal),
        "improved": improved, "evaluations": len(xs) + 1,
        # the training winner and the nominal settings on the validation draws (nan: no
        # candidate beat the nominal settings on the training draws)
        "validation_cost_best": float("nan") if val_best is None else float(val_best),
        "validation_cost_nominal": float("nan") if val_nominal is None else float(val_nominal),
        "runs": (len(xs) + 1 - int(sum(invalid))) * n_train
                + (0 if val_best is None else 2 * len(val)) + len(held),
        **hand_figures,
        **{f"refined.{p}": v for p, v in refined.items()},
        **robust.summary(after, prefix="after_"),
        "seconds": time.perf_counter() - t0, "status": "ok"}


class Mechanism:
    """The hand's part of the search (``stage.refine.hand``): the changed hands within its
    bounds (stages.lib.hands.variation), each with the designed plan re-fitted to it on the
    batch's workers, warm from the plan, at most ``iterations``."""

    def __init__(self, space: HandSpace, setup: Setup, goals: dict, fparams: dict,
                 whparams: dict, iterations: int) -> None:
        self.space, self.setup = space, setup
        self.goals, self.fparams, self.whparams = goals, fparams, whparams
        self.iterations = iterations

    @classmethod
    def from_config(cls, ctx: Any, node: dict | None, hand: Hand, setup: Setup
                    ) -> "Mechanism | None":
        if not node:
            return None
        if str(ctx.cfg.hand.kind) != "designed":
            ctx.log(f"the {ctx.cfg.hand.name} hand is built as it is: its mechanism is not "
                    f"searched, only the controller's settings")
            return None
        space = HandSpace(hand, Bounds.from_config(node))
        if not space.dim:
            return None
        c = ctx.cfg
        fparams, whparams = (OmegaConf.to_container(n, resolve=True)
                             for n in (c.stage.floating, c.stage.whole_hand))
        return cls(space, setup, ctx.inputs["motion"].arrays(), fparams, whparams,
                   int(node["iterations"]))

    def setups(self, evaluate: Any, points: list[np.ndarray]
               ) -> tuple[list[Setup | None], list[str]]:
        """Per point of the hand's space: its setup (the designed one where the point does
        not change the hand) or None and the bars its re-fitted plan misses."""
        jobs = [i for i, x in enumerate(points) if self.space.changes(x)]
        done = evaluate.map(refit_setup, [
            (self.setup, self.goals, self.fparams, self.whparams,
             self.space.hand_at(points[i]).to_dict(), self.iterations) for i in jobs])
        setups: list[Setup | None] = [self.setup] * len(points)
        why = [""] * len(points)
        for i, (s, w) in zip(jobs, done):
            setups[i], why[i] = s, w
        return setups, why

    def write_hand(self, ctx: Any, best: Setup, x: np.ndarray) -> None:
        """The refined hand's files: morphology.json (with the palm's pose, as a provider
        writes it), hand.urdf, hand.xml, and what changed (hand_changes.json)."""
        hand = Hand.from_dict(best.hand)
        ctx.write_json("morphology.json", {**hand.to_dict(),
                                           "base_pos": best.base_pos.tolist(),
                                           "base_quat": best.base_quat.tolist()})
        export.write(hand, ctx.out)
        ctx.write_json("hand_changes.json", {
            "units": "m, and deg for an axis's tilt",
            "changes": {n: float(v) for n, v in zip(self.space.names,
                                                    self.space.offsets(x))}})

    def change_figures(self, x: np.ndarray) -> dict[str, float]:
        """The largest change of each kind (m, deg)."""
        d = np.abs(self.space.offsets(x))
        out = {}
        for kind, key in (("lengths", "link_length_change_max"),
                          ("base_pos", "base_position_change_max"),
                          ("axes", "axis_change_max_deg"),
                          ("tip_radius", "tip_radius_change_max")):
            sel = [i for i, n in enumerate(self.space.names) if f".{kind}" in n]
            if sel:
                out[key] = float(d[sel].max())
        return out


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
            if improved else "# no candidate beat the nominal settings on the training and "
                             "the validation draws; these are they")
    ctx.path("refined.yaml").write_text(
        f"{head} ({task}). As overrides:\n#   python -m pipeline task={task} {overrides}\n"
        + OmegaConf.to_yaml(OmegaConf.create(node)))
