"""vertical_flip end to end under the default profile: cold (an empty cache) and cached.

    .venv/bin/python benchmarks/pipeline.py [task=vertical_flip] [profile=full] [overrides ...]

Each run is a fresh ``python -m pipeline`` process, as a researcher would start it, so the
figures include interpreter start-up and imports. Prints the seconds of every stage and the
wall time of both runs.
"""
from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def run(args: list[str]) -> tuple[float, dict]:
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "pipeline", *args], cwd=REPO,
                         capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if res.returncode != 0:
        print(res.stdout[-3000:], res.stderr[-3000:])
        raise SystemExit(f"the run failed (exit {res.returncode})")
    run_dir = [ln.split(": ", 1)[1] for ln in res.stdout.splitlines()
               if ln.startswith("run directory: ")][-1]
    return wall, json.loads((Path(run_dir) / "manifest.json").read_text())


def main(argv: list[str]) -> None:
    task, profile, extra = "vertical_flip", "full", []
    for a in argv:
        if a.startswith("task="):
            task = a[5:]
        elif a.startswith("profile="):
            profile = a[8:]
        else:
            extra.append(a)
    out = tempfile.mkdtemp(prefix="bench-pipeline-")
    args = [f"task={task}", f"profile={profile}", f"paths.outputs={out}", "progress=false",
            *extra]
    cold, m1 = run(args)
    warm, m2 = run(args)
    print(f"{task} under profile={profile}")
    print(f"{'stage':<16} {'cold s':>8} {'state':<9} {'cached s':>9} {'state':<9}")
    for name in m1["selected"]:
        rec, rec2 = m1["stages"][name], m2["stages"][name]
        print(f"{name:<16} {rec['seconds']:8.2f} {rec['state']:<9} {rec2['seconds']:9.2f} "
              f"{rec2['state']:<9}")
    print(f"{'wall (process)':<16} {cold:8.2f} {'':<9} {warm:9.2f}")


if __name__ == "__main__":
    main(sys.argv[1:])
