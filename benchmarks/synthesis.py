"""Synthesis seconds per task under a profile (default ci), with the design it reached.

    .venv/bin/python benchmarks/synthesis.py [tasks=a,b] [profile=ci] [overrides ...]

Runs motion, floating and synthesis (until=synthesis) in a temporary outputs
directory and prints one row per task: seconds, joints per finger, tracking, penetration,
controllability and whether the design is valid.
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
    out = Path(tempfile.mkdtemp(prefix="bench-synthesis-"))
    print(f"{'task':<28} {'seconds':>8} {'joints':<16} {'track mm':>9} {'pen mm':>8} "
          f"{'ctrl':>6}  valid")
    for t in tasks:
        _, res = run_quiet([f"task={t}", f"profile={profile}", "until=synthesis",
                            f"paths.outputs={out}", "progress=false", *extra])
        rec = res.records.get("synthesis")
        m = rec.metrics if rec is not None else {}
        joints = [m.get(f"joints_finger{i}") for i in range(int(m.get("fingers", 0)))]
        print(f"{t:<28} {rec.seconds if rec else 0:8.1f} {str(joints):<16} "
              f"{1e3 * m.get('tracking_max', float('nan')):9.2f} "
              f"{1e3 * m.get('penetration_max', float('nan')):8.2f} "
              f"{m.get('controllability_max', float('nan')):6.3f}  {m.get('valid')}")


if __name__ == "__main__":
    t0 = time.perf_counter()
    main(sys.argv[1:])
    print(f"total {time.perf_counter() - t0:.1f} s")
