"""Regression over the task catalogue: ``python -m pipeline.regress [tasks=[a,b]] [update=true]``.

Every task (or the listed ones) runs through the DAG under ``profile=ci``, in parallel on Dask
(``workers=N`` local processes, or ``address=tcp://...``); each task's metrics are compared
with ``tests/baselines/<task>.json`` and a table is printed. Exit code 1 on any regression
(a metric out of tolerance, a missing metric, a failed stage, a missing baseline); 0 otherwise.
A stage whose failure the baseline records (``states``) is a known shortfall, not a
regression, and is listed as such.
``update=true`` rewrites the baselines from this run, keeping their tolerances;
``update=true variants=all`` (or a list of :data:`pipeline.spread.VARIANTS`) also reruns the
catalogue under each machine variant and stores each figure's measured spread as its
tolerance. ``order=reverse`` submits the tasks in reverse order, ``results=FILE`` writes the
raw results as JSON. Any other ``key=value`` is passed to every task as a Hydra override
(e.g. ``paths.outputs=/tmp/x``).

What is compared: exactly, every stage's state and every boolean and string (validity,
simulated success, statuses); within tolerance, the figures: each within the spread measured
for it across machine variants (``spread`` in the baseline), or, for a baseline without one,
the hand-set tolerances below. Every baseline records the environment it was made in; when
today's differs (kernels, library versions), the regression says so above its failures.

Shared tolerances and ignored metrics for every task live in ``tests/baselines/
tolerances.json`` (``{"tolerances": {pattern: {"rel": .., "abs": ..}}, "ignore": [..]}``);
a task's baseline file may add its own. A baseline file::

    {"task": ..., "profile": "ci",
     "metrics": {"motion.frames": 33, ...},
     "tolerances": {"default": {"rel": 0.01, "abs": 1e-06}, "floating.cost": {"rel": 0.1}},
     "ignore": ["*.seconds"]}
"""
from __future__ import annotations

import fnmatch
import json
import math
import sys
import time
from pathlib import Path
from typing import Any, Sequence

from pipeline import numerics
from pipeline.paths import CONF_DIR, REPO

BASELINES = REPO / "tests" / "baselines"
DEFAULT_TOL = {"rel": 0.01, "abs": 1e-6}
DEFAULT_IGNORE = ["*.seconds"]


def catalogue() -> list[str]:
    return sorted(p.stem for p in (CONF_DIR / "task").glob("*.yaml"))


def run_task(task: str, overrides: Sequence[str]) -> dict[str, Any]:
    """Runs on a worker: compose the task under profile=ci and run the DAG; its lines (the
    project's log records and anything printed) are the result's ``log``."""
    from pipeline import logs

    t0 = time.perf_counter()
    with logs.captured() as buf:
        return _run_task(task, overrides, buf, t0)


def _run_task(task: str, overrides: Sequence[str], buf: Any, t0: float) -> dict[str, Any]:
    import contextlib

    from pipeline.compose import compose_config, explain
    from pipeline.runner import prepare, run_pipeline

    try:
        with contextlib.redirect_stdout(buf):
            cfg = compose_config([f"task={task}", "profile=ci", "progress=false", *overrides])
            result = run_pipeline(cfg, prepare(cfg))
    except Exception as exc:
        return {"task": task, "ok": False, "error": explain(exc), "metrics": {},
                "records": {}, "seconds": time.perf_counter() - t0, "log": buf.getvalue()}
    flat: dict[str, Any] = {}
    for stage, metrics in result.metrics().items():
        for k, v in metrics.items():
            if isinstance(v, (bool, int, float, str)):
                flat[f"{stage}.{k}"] = v
    records = {n: {"state": r.state, "status": r.status, "reason": r.reason}
               for n, r in result.records.items()}
    return {"task": task, "ok": result.ok, "error": "", "metrics": flat, "records": records,
            "seconds": time.perf_counter() - t0, "log": buf.getvalue(),
            "run_dir": str(result.run_dir), "numerics": numerics.state(),
            "environment": environment(cfg)}


def environment(cfg: Any) -> dict[str, Any]:
    """What a baseline records of where it was made: the numerics (kernels, machine) and the
    exact versions of the libraries that enter the cache keys."""
    from pipeline.digest import library_versions

    return {**numerics.environment(),
            "libraries": library_versions(tuple(cfg.cache.libraries))}


def environment_differences(have: dict | None, want: dict | None) -> list[str]:
    """How today's environment differs from a baseline's in what moves the numbers: the
    kernels numpy and OpenBLAS run, the pins, the library versions."""
    if not have or not want:
        return [] if have == want else ["no environment recorded"]
    out = []
    if have.get("numpy_simd") != want.get("numpy_simd"):
        out.append(f"numpy SIMD {have.get('numpy_simd')} (baseline {want.get('numpy_simd')})")
    cores = lambda e: sorted({b.get("core") for b in e.get("blas", [])})  # noqa: E731
    if cores(have) != cores(want):
        out.append(f"OpenBLAS kernels {cores(have)} (baseline {cores(want)})")
    if have.get("mode") != want.get("mode"):
        out.append(f"numerics {have.get('mode')} (baseline {want.get('mode')})")
    libs_h, libs_w = have.get("libraries", {}), want.get("libraries", {})
    for name in sorted(set(libs_h) | set(libs_w)):
        if libs_h.get(name) != libs_w.get(name):
            out.append(f"{name} {libs_h.get(name)} (baseline {libs_w.get(name)})")
    return out


def shared_spec(base_dir: Path) -> dict:
    path = base_dir / "tolerances.json"
    return json.loads(path.read_text()) if path.is_file() else {}


def with_shared(baseline: dict | None, shared: dict) -> dict | None:
    """The task's baseline with the shared tolerances and ignores under its own."""
    if baseline is None:
        return None
    merged = dict(baseline)
    merged["tolerances"] = {**shared.get("tolerances", {}), **baseline.get("tolerances", {})}
    merged["ignore"] = sorted(set(shared.get("ignore", [])) | set(baseline.get("ignore",
                                                                           DEFAULT_IGNORE)))
    return merged


def _tol(baseline: dict, key: str) -> dict:
    tols = baseline.get("tolerances", {})
    out = dict(DEFAULT_TOL)
    out.update(tols.get("default", {}))
    for pattern, t in tols.items():
        if pattern != "default" and fnmatch.fnmatch(key, pattern):
            out.update(t)
    return out


def compare(result: dict, baseline: dict | None) -> list[str]:
    """What regressed: one text per problem (empty when the run matches its baseline).

    A stage that fails (and the stages it skips) is a regression unless the baseline
    records that same state for it (``states``: a known shortfall, kept in the open); the
    metrics of the stages that ran are compared either way."""
    problems = []
    known = (baseline or {}).get("states", {})
    if not result["ok"]:
        if result["error"]:
            return [result["error"]]
        for n, r in result["records"].items():
            if r["state"] not in ("computed", "cached") and known.get(n) != r["state"]:
                problems.append(f"{n}: {r['state']} ({r['reason']})")
        if problems or not known:
            return problems or ["run failed"]
    if baseline is None:
        return ["no baseline (run with update=true)"]
    ignore = baseline.get("ignore", DEFAULT_IGNORE)
    got = result["metrics"]
    for key, want in sorted(baseline["metrics"].items()):
        if any(fnmatch.fnmatch(key, pat) for pat in ignore):
            continue
        if key not in got:
            problems.append(f"{key}: missing (baseline {want!r})")
            continue
        have = got[key]
        if isinstance(want, bool) or isinstance(have, bool) or isinstance(want, str):
            if have != want:
                problems.append(f"{key}: {have!r} != baseline {want!r}")
            continue
        a, b = float(have), float(want)
        if math.isnan(a) or math.isnan(b):
            if not (math.isnan(a) and math.isnan(b)):
                problems.append(f"{key}: {a} vs baseline {b}")
            continue
        spread = baseline.get("spread")
        if spread is not None:
            # the figure's measured spread across machine variants (0: it reproduces exactly)
            allowed = float(spread.get(key, 0.0))
            if abs(a - b) > allowed:
                problems.append(f"{key}: {a!r} vs baseline {b!r}, beyond its measured spread "
                                f"{allowed:g}")
            continue
        tol = _tol(baseline, key)
        if abs(a - b) > tol["abs"] + tol["rel"] * abs(b):
            problems.append(f"{key}: {a:.6g} vs baseline {b:.6g} "
                            f"(tolerance abs {tol['abs']:g} + rel {tol['rel']:g})")
    return problems


def write_baseline(result: dict, path: Path, shared: dict,
                   spread: dict | None = None) -> None:
    """The baseline from a run; ``spread`` the task's record from :func:`pipeline.spread.
    task_spread` (without one, the baseline has no measured spread and falls back on the
    hand-set tolerances until ``variants=`` measures it)."""
    old = json.loads(path.read_text()) if path.is_file() else {}
    ignore = set(old.get("ignore", DEFAULT_IGNORE)) | set(shared.get("ignore", []))
    data = {
        "task": result["task"], "profile": "ci",
        "states": {n: ("ok" if r["state"] in ("computed", "cached") else r["state"])
                   for n, r in result["records"].items()},
        # a known shortfall says why, in the open
        "reasons": {n: r["reason"] for n, r in result["records"].items()
                    if r["state"] not in ("computed", "cached")},
        "metrics": {k: v for k, v in sorted(result["metrics"].items())
                    if not any(fnmatch.fnmatch(k, p) for p in ignore)},
        "tolerances": old.get("tolerances", {}),
        "ignore": old.get("ignore", list(DEFAULT_IGNORE)),
        "environment": result.get("environment", {}),
        # what the task took (not compared): the next run starts the longest tasks first. A
        # run served wholly from the cache says nothing of that; the recorded time stays
        "seconds": (round(float(result.get("seconds", 0.0)), 1)
                    if any(r["state"] == "computed" for r in result["records"].values())
                    or "seconds" not in old else old["seconds"]),
    }
    if spread is not None:
        data["spread"] = {k: v for k, v in spread["spread"].items()
                          if not any(fnmatch.fnmatch(k, p) for p in ignore)}
        data["variants"] = {"identical": spread["identical"], "unstable": spread["unstable"]}
    path.write_text(json.dumps(data, indent=2, sort_keys=False) + "\n")


def parse_args(argv: Sequence[str]) -> tuple[dict[str, Any], list[str]]:
    opts: dict[str, Any] = {"tasks": None, "update": False, "workers": 2, "address": None,
                            "baselines": str(BASELINES), "variants": [], "order": "longest",
                            "results": None}
    rest = []
    for a in argv:
        key, sep, val = a.partition("=")
        if not sep:
            raise SystemExit(f"regress: expected key=value, got {a!r}")
        if key == "tasks":
            names = [t.strip() for t in val.strip("[]").split(",") if t.strip()]
            opts["tasks"] = names
        elif key == "update":
            opts["update"] = val.lower() in ("1", "true", "yes")
        elif key == "workers":
            opts["workers"] = int(val)
        elif key in ("address", "baselines", "results"):
            opts[key] = val
        elif key == "order":
            if val not in ("longest", "reverse"):
                raise SystemExit(f"regress: order: allowed: longest, reverse (got {val!r})")
            opts["order"] = val
        elif key == "variants":
            from pipeline.spread import VARIANTS

            names = [t.strip() for t in val.strip("[]").split(",") if t.strip()]
            names = list(VARIANTS) if names == ["all"] else names
            bad = [n for n in names if n not in VARIANTS]
            if bad:
                raise SystemExit(f"regress: variants: allowed: all, {', '.join(VARIANTS)} "
                                 f"(got {bad!r})")
            opts["variants"] = names
        else:
            rest.append(a)
    return opts, rest


def longest_first(tasks: Sequence[str], base_dir: Path = BASELINES) -> list[str]:
    """The tasks ordered by the seconds their baselines record, longest first; a task
    without a recorded time counts as the longest."""
    def cost(t: str) -> float:
        path = base_dir / f"{t}.json"
        try:
            return float(json.loads(path.read_text()).get("seconds", math.inf))
        except (OSError, ValueError):
            return math.inf
    return sorted(tasks, key=lambda t: (-cost(t), t))


def _run_all(tasks: Sequence[str], overrides: Sequence[str], address: str | None,
             workers: int, order: str = "longest") -> dict[str, dict]:
    """Every task on the cluster (a local one, or the scheduler at ``address``)."""
    from distributed import as_completed

    from pipeline.cluster import dask_client
    from pipeline.progress import counter

    results: dict[str, dict] = {}
    with dask_client(address, workers) as client:
        # longest first (by the baselines' last timings; unknown ones first of all), so that
        # no long task is left to run alone at the end
        ordered = longest_first(tasks) if order == "longest" else list(reversed(tasks))
        futures = {client.submit(run_task, t, overrides, pure=False, key=f"regress-{t}"): t
                   for t in ordered}
        with counter("tasks", len(futures), log=lambda m: print(m, flush=True)) as advance:
            for fut in as_completed(list(futures), loop=client.loop):
                t = futures[fut]
                try:
                    results[t] = fut.result()
                except Exception as exc:  # the worker died
                    results[t] = {"task": t, "ok": False, "error": f"worker: {exc}",
                                  "metrics": {}, "records": {}, "seconds": 0.0, "log": ""}
                advance(t)
    return results


def main(argv: Sequence[str] | None = None) -> int:
    opts, overrides = parse_args(sys.argv[1:] if argv is None else argv)
    from pipeline.errors import ConfigError

    try:
        numerics.mode()
    except ConfigError as exc:
        print(exc.line(), file=sys.stderr)
        return 2
    known = catalogue()
    tasks = opts["tasks"] or known
    unknown = [t for t in tasks if t not in known]
    if unknown:
        print(f"config error: tasks: allowed: {', '.join(known)} (got {unknown!r})",
              file=sys.stderr)
        return 2
    from rich.console import Console
    from rich.table import Table

    from pipeline.cluster import ClusterError

    # a pipe gets the width of a terminal, not rich's 80 columns
    console = Console(stderr=False, width=None if sys.stdout.isatty() else 150)
    t0 = time.perf_counter()
    try:
        results = _run_all(tasks, overrides, opts["address"], opts["workers"], opts["order"])
    except ClusterError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    if opts["results"]:
        Path(opts["results"]).write_text(json.dumps(results, indent=1, default=str))
    base_dir = Path(opts["baselines"])
    shared = shared_spec(base_dir)
    spreads: dict[str, dict] = {}
    if opts["update"] and opts["variants"]:
        from pipeline.spread import measure

        outputs = next((o.partition("=")[2] for o in reversed(overrides)
                        if o.startswith("paths.outputs=")), "outputs")
        ignore = sorted(set(DEFAULT_IGNORE) | set(shared.get("ignore", [])))
        spreads, envs = measure(tasks, overrides, opts["variants"], results,
                                Path(outputs).expanduser().resolve() / "variants", ignore)
        for name, e in envs.items():
            same = sum(bool(s["identical"].get(name)) for s in spreads.values())
            print(f"variant {name}: bit-identical on {same} of {len(spreads)} tasks; "
                  f"computed with {json.dumps(e['numerics'].get('numpy_simd'))}, "
                  f"{sorted({b['core'] for b in e['numerics'].get('blas', [])})}")
    env_notes: set[str] = set()
    table = Table("task", "stages", "metrics", "seconds", "result", title="regression")
    failed = 0
    details = []
    for t in tasks:
        r = results[t]
        path = base_dir / f"{t}.json"
        if opts["update"] and not r["error"]:
            base_dir.mkdir(parents=True, exist_ok=True)
            write_baseline(r, path, shared, spreads.get(t))
        baseline = with_shared(json.loads(path.read_text()) if path.is_file() else None, shared)
        problems = compare(r, baseline)
        if problems and baseline is not None:
            env_notes.update(environment_differences(r.get("environment"),
                                                     baseline.get("environment")))
        stages = " ".join(f"{n}:{v['state']}" for n, v in r["records"].items())
        short = [n for n, v in r["records"].items() if v["state"] not in ("computed", "cached")]
        verdict = ("[green]ok[/]" if not short else "[yellow]ok, known: " + ", ".join(
            f"{n} {r['records'][n]['state']}" for n in short) + "[/]")
        table.add_row(t, stages, str(len(r["metrics"])), f"{r['seconds']:.1f}",
                      verdict if not problems else f"[red]{len(problems)} regressed[/]")
        if problems:
            failed += 1
            details.extend(f"{t}: {p}" for p in problems)
    console.print(table)
    if env_notes:
        print("today's environment differs from the failing baselines': "
              + "; ".join(sorted(env_notes)))
    for d in details:
        print(d)
    print(f"{len(tasks) - failed} passed, {failed} failed "
          f"in {time.perf_counter() - t0:.1f} s" + (" (baselines updated)" if opts["update"]
                                                   else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
