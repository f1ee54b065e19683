"""Robustness before and after the CMA-ES refinement (``pipeline=robust``), of the
controller's settings alone and of the mechanism with them, and the wall time of one
refinement generation on 1 and on 2 Dask workers.

    .venv/bin/python benchmarks/robustness.py [tasks=a,b,c] [profile=ci] [timing=false]
                                              [overrides ...]

For every task: the success rate over the held-out perturbation draws (the ``robustness``
set, which the refinement never optimises on) with the nominal settings and the designed
hand; after refining the controller's settings only (``stage.refine.hand=null``); after
refining the mechanism too (each candidate hand with the plan re-fitted to it); the
difference of the two in percentage points, whether the refined hand is the design or a
changed one, how many candidate hands' re-fitted plans missed a bar, and each run's wall
time. Unless ``profile=full`` is given, the plans come from the ci profile and
the refinement runs with the full profile's budget (12 training draws, 6 candidates, 3
generations). Then one generation of the first task (its candidates times its training
draws, the same batch of Dask tasks the stage submits) is timed on a local cluster of 1 and
of 2 worker processes, each cluster warmed up first (its workers' imports are a start-up
cost, paid once per stage, not per generation).

Runs in a temporary outputs directory unless ``paths.outputs=`` or ``cache.dir=`` says
otherwise (a catalogue cache makes the plans free).
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from _args import tasks_profile_overrides  # noqa: E402

DEFAULT_TASKS = ["egg_rotate", "horizontal", "draw_triangle"]
#: the refinement's budget with ci plans (profile/full.yaml's)
FULL_BUDGET = ["profile.refine.samples=12", "profile.refine.popsize=6",
               "profile.refine.generations=3"]


def generation_seconds(run, workers: int) -> tuple[float, int]:
    """One generation's batch of the run's refinement on ``workers`` local workers."""
    import numpy as np
    from omegaconf import OmegaConf

    from pipeline.cache import Entry
    from stages.lib.hands.morphology import Hand
    from stages.lib.physics import robust
    from stages.lib.physics.evaluate import trials
    from stages.lib.physics.perturb import n_links
    from stages.lib.physics.search_space import Space
    from stages.lib.physics.trial import Setup

    cfg = run.config
    node = lambda n: OmegaConf.to_container(n, resolve=True)  # noqa: E731
    where = run.stages["whole_hand"].path
    entry = Entry("whole_hand", where.name, where)
    params = node(cfg.stage.simulate)
    setup = Setup.from_entry(node(cfg.task), node(cfg.object), params, entry)
    budget = node(cfg.profile.refine)
    draws = robust.perturbation_set(node(cfg.robustness), n_links(Hand.from_dict(setup.hand)),
                                    robust.TRAINING, n=int(budget["samples"]))
    space = Space(node(cfg.stage.refine)["parameters"])
    rng = np.random.default_rng(0)
    xs = np.clip(space.unit(params) + 0.25 * rng.standard_normal((int(budget["popsize"]),
                                                                  len(space.names))), 0, 1)
    settings = [space.settings(params, x) for x in xs for _ in draws]
    with trials(setup, {"workers": workers}) as evaluate:
        evaluate([params] * workers, draws[:1] * workers)  # the workers' imports
        t0 = time.perf_counter()
        evaluate(settings, draws * len(xs))
        return time.perf_counter() - t0, len(settings)


def main(argv: list[str]) -> None:
    from pipeline import api

    timing = True
    rest = []
    for a in argv:
        if a.startswith("timing="):
            timing = a[7:].lower() in ("1", "true", "yes")
        else:
            rest.append(a)
    tasks, profile, extra = tasks_profile_overrides(rest)
    if not any(a.startswith("tasks=") for a in rest):
        tasks = DEFAULT_TASKS
    if not any(o.startswith(("paths.outputs=", "cache.dir=")) for o in extra):
        extra.append(f"paths.outputs={tempfile.mkdtemp(prefix='bench-robustness-')}")
    budget = [] if profile == "full" else FULL_BUDGET
    print(f"profile={profile}, pipeline=robust {' '.join(budget + extra)}")
    print("held-out success over the same draws: before (nominal settings, designed hand), "
          "after refining the controller's settings only (stage.refine.hand=null), and after "
          "refining the mechanism with them")
    print(f"{'task':<22} {'held-out':>8} {'before':>7} {'ctrl':>6} {'mech':>6} "
          f"{'mech-ctrl pp':>12} {'hand':>8} {'invalid':>7} {'s ctrl':>7} {'s mech':>7}")
    runs = []
    for task in tasks:
        row = {}
        for name, more in (("ctrl", ["stage.refine.hand=null"]), ("mech", [])):
            t0 = time.perf_counter()
            run = api.run([f"task={task}", f"profile={profile}", "pipeline=robust", *budget,
                           *extra, *more])
            r = run.stages.get("refine")
            if r is None or not r.ok:
                why = r.reason if r is not None else "not reached"
                failed = [s.name for s in run.stages.values() if not s.ok]
                row = {"why": why or ", ".join(failed)}
                break
            row[name] = (r.metrics, time.perf_counter() - t0)
            if name == "ctrl":
                runs.append(run)
        if "why" in row:
            print(f"{task:<22} refine did not run: {row['why']}")
            continue
        (mc, sc), (mm, sm) = row["ctrl"], row["mech"]
        print(f"{task:<22} {int(mc['after_samples']):>8} {100 * mc['success_before']:>6.0f}% "
              f"{100 * mc['success_after']:>5.0f}% {100 * mm['success_after']:>5.0f}% "
              f"{100 * (mm['success_after'] - mc['success_after']):>+12.0f} "
              f"{'changed' if mm.get('hand_changed') else 'design':>8} "
              f"{int(mm.get('refits_invalid', 0)):>7} {sc:>7.0f} {sm:>7.0f}", flush=True)
    if timing and runs:
        print(f"\none generation of {tasks[0]}'s refinement:")
        print(f"{'workers':>7} {'runs':>5} {'seconds':>8} {'speed-up':>9}")
        base = None
        for w in (1, 2):
            s, n = generation_seconds(runs[0], w)
            base = base or s
            print(f"{w:>7} {n:>5} {s:>8.1f} {base / s:>8.2f}x", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
