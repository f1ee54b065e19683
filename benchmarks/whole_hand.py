"""Whole-hand seconds per task under a profile (default ci), with the plan's figures.

    .venv/bin/python benchmarks/whole_hand.py [tasks=a,b] [profile=ci] [hand=designed]
                                              [overrides ...]

Runs the DAG up to whole_hand in a temporary outputs directory and prints one row per task:
the hand provider's and whole_hand's seconds, tip-to-contact, penetration, torque against
its limit, slip on the object and the fingertip, and whether the plan is valid.
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from _args import run_quiet, tasks_profile_overrides  # noqa: E402


def main(argv: list[str]) -> None:
    tasks, profile, extra = tasks_profile_overrides(argv)
    out = Path(tempfile.mkdtemp(prefix="bench-whole-hand-"))
    print(f"{'task':<28} {'hand s':>7} {'whole s':>8} {'tip mm':>7} {'pen mm':>7} "
          f"{'torque':>7} {'slip obj mm':>11} {'slip tip mm':>11}  valid")
    for t in tasks:
        cfg, res = run_quiet([f"task={t}", f"profile={profile}", f"paths.outputs={out}",
                              "progress=false", *extra])
        provider = res.records.get(str(cfg.hand.stage))
        rec = res.records.get("whole_hand")
        m = rec.metrics if rec is not None and rec.state in ("computed", "cached") else {}
        if not m:
            why = next((f"{n}: {r.reason}" for n, r in res.records.items()
                        if r.state == "failed"), "")
            print(f"{t:<28} {provider.seconds if provider else 0:7.1f} {'-':>8}  {why}")
            continue
        print(f"{t:<28} {provider.seconds:7.1f} {rec.seconds:8.1f} "
              f"{1e3 * m['tip_contact_distance_max']:7.2f} {1e3 * m['penetration_max']:7.2f} "
              f"{m['torque_ratio_max']:7.3f} {1e3 * m['slip_object_total']:11.1f} "
              f"{1e3 * m['slip_finger_total']:11.1f}  {m['valid']}")


if __name__ == "__main__":
    t0 = time.perf_counter()
    main(sys.argv[1:])
    print(f"total {time.perf_counter() - t0:.1f} s")
