"""A task end to end, cold (an empty cache) and cached, for the working tree and, beside it
in the same run on the same machine, for a named commit.

    .venv/bin/python benchmarks/pipeline.py [--against REV] [--regression]
        [task=vertical_flip] [profile=full] [overrides ...]

Each run is a fresh ``python -m pipeline`` process, as a researcher would start it, so the
figures include interpreter start-up and imports. ``--against REV``: the commit's files
(``git archive``, into a temporary folder: the repository is not touched) run with the same
interpreter and libraries, each tree into an outputs folder of its own. ``--regression``:
also the catalogue regression (``python -m pipeline.regress``, cold) of each tree. Prints
the seconds of every stage and the wall time of every run, and the ratios.
"""
from __future__ import annotations

import argparse
import io
import json
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def run(tree: Path, args: list[str]) -> tuple[float, dict]:
    """One ``python -m pipeline`` in ``tree``: its wall time and its manifest."""
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "pipeline", *args], cwd=tree,
                         capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if res.returncode != 0:
        print(res.stdout[-3000:], res.stderr[-3000:])
        raise SystemExit(f"the run in {tree} failed (exit {res.returncode})")
    run_dir = [ln.split(": ", 1)[1] for ln in res.stdout.splitlines()
               if ln.startswith("run directory: ")][-1]
    return wall, json.loads((Path(run_dir) / "manifest.json").read_text())


def regression(tree: Path, outputs: Path) -> float:
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "pipeline.regress",
                          f"paths.outputs={outputs}", f"results={outputs / 'regress.json'}"],
                         cwd=tree, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if res.returncode not in (0, 1):  # 1: a task differs from its baseline, still timed
        print(res.stdout[-3000:], res.stderr[-3000:])
        raise SystemExit(f"the regression in {tree} failed (exit {res.returncode})")
    return wall


def checkout(rev: str, into: Path) -> Path:
    """The files of commit ``rev`` under ``into`` (git archive: nothing in the repository
    changes)."""
    data = subprocess.run(["git", "archive", "--format=tar", rev], cwd=REPO,
                          capture_output=True, check=True).stdout
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        try:
            tar.extractall(into, filter="data")
        except TypeError:  # a Python without extraction filters (before 3.10.12)
            tar.extractall(into)
    return into


def measure(tree: Path, args: list[str], outputs: Path, with_regression: bool) -> dict:
    out = [f"paths.outputs={outputs}", "progress=false"]
    cold, m1 = run(tree, [*args, *out])
    cached, m2 = run(tree, [*args, *out])
    res = {"cold": cold, "cached": cached, "selected": m1["selected"],
           "stages": {n: (m1["stages"][n]["seconds"], m2["stages"][n]["seconds"],
                          m2["stages"][n]["state"]) for n in m1["selected"]}}
    if with_regression:
        res["regression"] = regression(tree, outputs / "regress")
    return res


def main(argv: list[str]) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", metavar="REV", help="a commit to measure beside the tree")
    ap.add_argument("--regression", action="store_true", help="time the regression too")
    opts, extra = ap.parse_known_args(argv)
    task = next((a[5:] for a in extra if a.startswith("task=")), "vertical_flip")
    profile = next((a[8:] for a in extra if a.startswith("profile=")), "full")
    args = [f"task={task}", f"profile={profile}",
            *[a for a in extra if not a.startswith(("task=", "profile="))]]
    with tempfile.TemporaryDirectory(prefix="bench-pipeline-") as tmp:
        trees = {"tree": REPO}
        if opts.against:
            trees[opts.against] = checkout(opts.against, Path(tmp) / "head")
        results = {name: measure(path, args, Path(tmp) / f"out-{i}", opts.regression)
                   for i, (name, path) in enumerate(trees.items())}
    names = list(results)
    print(f"{task} under profile={profile}; seconds")
    head = f"{'':<16}" + "".join(f"{n + ' cold':>16}{n + ' cached':>16}" for n in names)
    print(head)
    for stage in results["tree"]["selected"]:
        row = f"{stage:<16}"
        for n in names:
            cold, cached, _ = results[n]["stages"].get(stage, (float("nan"),) * 2 + ("",))
            row += f"{cold:16.2f}{cached:16.2f}"
        print(row)
    row = f"{'wall (process)':<16}"
    for n in names:
        row += f"{results[n]['cold']:16.2f}{results[n]['cached']:16.2f}"
    print(row)
    if opts.regression:
        print(f"{'regression':<16}" + "".join(f"{results[n]['regression']:16.1f}{'':>16}"
                                             for n in names))
    if opts.against:
        a, b = results["tree"], results[opts.against]
        print(f"tree / {opts.against}: cold {a['cold'] / b['cold']:.2f}, "
              f"cached {a['cached'] / b['cached']:.2f}"
              + (f", regression {a['regression'] / b['regression']:.2f}"
                 if opts.regression else ""))


if __name__ == "__main__":
    main(sys.argv[1:])
