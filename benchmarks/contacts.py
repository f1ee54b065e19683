"""Automatic initial contacts against the catalogue's hand-written ones.

    .venv/bin/python benchmarks/contacts.py [tasks=a,b,c] [profile=ci] [overrides ...]

For every task: the exact-cone epsilon of its hand-written contacts and of the contacts the
``contacts`` stage chooses (``task.contacts=auto``, as many as the task has), both measured
by the stage at the start pose; then the whole pipeline from the chosen contacts: whether
the whole-hand plan is valid and whether its simulation succeeds. The last two columns give
the hand-written plan's states from the stored regression baselines (tests/baselines), for
comparison. A final line counts the tasks where the chosen epsilon is at least the
hand-written one and where the plan from the chosen contacts is valid.

Runs in a temporary outputs directory unless ``paths.outputs=`` or ``cache.dir=`` says
otherwise.
"""
from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from _args import tasks_profile_overrides  # noqa: E402

BASELINES = Path(__file__).resolve().parent.parent / "tests" / "baselines"


def baseline_states(task: str) -> dict[str, str]:
    try:
        return json.loads((BASELINES / f"{task}.json").read_text())["states"]
    except (OSError, KeyError, ValueError):
        return {}


def main(argv: list[str]) -> None:
    from omegaconf import OmegaConf

    from pipeline import api
    from pipeline.compose import compose_config
    from stages.lib.tasks.model import hand_contact_count

    tasks, profile, extra = tasks_profile_overrides(argv)
    if not any(o.startswith(("paths.outputs=", "cache.dir=")) for o in extra):
        extra.append(f"paths.outputs={tempfile.mkdtemp(prefix='bench-contacts-')}")
    print(f"profile={profile} {' '.join(extra)}")
    print(f"{'task':<28} {'N':>2} {'eps given':>9} {'eps auto':>9} {'ratio':>6} "
          f"{'whole_hand':>10} {'simulate':>9} {'given wh':>9} {'given sim':>9} {'seconds':>8}")
    at_least = valid = simulated = 0
    for task in tasks:
        t0 = time.perf_counter()
        base = [f"task={task}", f"profile={profile}", *extra]
        n = hand_contact_count(OmegaConf.to_container(compose_config(base).task, resolve=True))
        given = api.run([*base, "until=contacts"]).stages["contacts"]
        auto = api.run([*base, "task.contacts=auto", f"task.n_contacts={n}"])
        c = auto.stages["contacts"]
        states = {k: (s.status or s.state) for k, s in auto.stages.items()}
        e_given = float(given.metrics.get("epsilon", float("nan")))
        e_auto = float(c.metrics.get("epsilon", float("nan"))) if c.ok else float("nan")
        ok_eps = e_auto >= e_given
        at_least += ok_eps
        wh = auto.stages.get("whole_hand")
        sim = auto.stages.get("simulate")
        valid += bool(wh is not None and wh.ok)
        simulated += bool(sim is not None and sim.ok and sim.metrics.get("success"))
        b = baseline_states(task)
        sim_text = ("success" if sim.metrics.get("success") else "fails") if (
            sim is not None and sim.ok) else states.get("simulate", "-")
        print(f"{task:<28} {n:>2} {e_given:>9.4f} {e_auto:>9.4f} "
              f"{e_auto / e_given if e_given > 0 else float('nan'):>6.2f} "
              f"{states.get('whole_hand', '-'):>10} {sim_text:>9} {b.get('whole_hand', '-'):>9} "
              f"{b.get('simulate', '-'):>9} {time.perf_counter() - t0:>8.0f}", flush=True)
    print(f"\n{len(tasks)} tasks: automatic epsilon >= hand-written on {at_least}; valid "
          f"whole-hand plan from the automatic contacts on {valid}; simulated success on "
          f"{simulated}")


if __name__ == "__main__":
    main(sys.argv[1:])
