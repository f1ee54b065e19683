"""How far the regression's figures move across machine variants, measured.

``python -m pipeline.regress update=true variants=all`` runs the catalogue once as the
reference (the baselines), then once per variant below in a child process with that variant's
environment, worker count and task order, each into an outputs folder of its own
(``<paths.outputs>/variants/<variant>``, so nothing is served from the reference's cache; its
results stay beside it as ``<variant>.json``). Per task and figure, the largest distance from the
reference is the figure's ``spread``, stored with the baseline and used as its tolerance.

- Variants with the pins on emulate machines whose BLAS kernels, thread counts, worker count
  or task order differ: the pins must make them bit-identical to the reference
  (``identical`` in the baselines' record). One that is not names a cause to remove.
- Variants with the pins off (``HANDDESIGN_NUMERICS=native``) compute with other kernels, as a
  machine the pins cannot hold would (one without AVX2, or a user's choice): they set the
  spread. A verdict that such a variant flips is recorded as ``unstable`` (a knife-edge the
  design should not have), never widened: verdicts are compared exactly.
"""
from __future__ import annotations

import fnmatch
import json
import math
import os
import subprocess
import sys
from pathlib import Path
from typing import Any, Sequence

from pipeline.paths import REPO

#: name: environment over the reference's, worker count, task order
VARIANTS: dict[str, dict[str, Any]] = {
    # the pins hold: another BLAS kernel and more threads asked for by the environment, one
    # worker running every task in turn (state carried from task to task) in reverse order,
    # another hash seed
    "pinned_other_machine": {
        "env": {"OPENBLAS_CORETYPE": "Sandybridge", "OPENBLAS_NUM_THREADS": "2",
                "OMP_NUM_THREADS": "2", "PYTHONHASHSEED": "1"},
        "workers": 1, "order": "reverse", "pinned": True},
    # the pins off: OpenBLAS's AVX (Sandybridge) kernels
    "native_blas_sandybridge": {
        "env": {"HANDDESIGN_NUMERICS": "native", "OPENBLAS_CORETYPE": "Sandybridge"},
        "workers": 2, "order": "longest", "pinned": False},
    # the pins off: a CPU without AVX2 (numpy's baseline loops, OpenBLAS's AVX kernels)
    "native_no_avx2": {
        "env": {"HANDDESIGN_NUMERICS": "native", "OPENBLAS_CORETYPE": "Sandybridge",
                "NPY_DISABLE_CPU_FEATURES": "X86_V3"},
        "workers": 2, "order": "reverse", "pinned": False},
}


def numeric(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def distance(a: Any, b: Any) -> float:
    """|a - b| for two figures; 0 for two NaNs, inf for one."""
    x, y = float(a), float(b)
    if math.isnan(x) or math.isnan(y):
        return 0.0 if math.isnan(x) and math.isnan(y) else math.inf
    return abs(x - y)


def run_variant(name: str, tasks: Sequence[str], overrides: Sequence[str],
                work: Path) -> dict[str, dict]:
    """The catalogue (or ``tasks``) under one variant, in a child process; its results."""
    spec = VARIANTS[name]
    out = work / name
    results = work / f"{name}.json"
    env = {**os.environ, **spec["env"]}
    cmd = [sys.executable, "-m", "pipeline.regress", f"results={results}",
           f"workers={spec['workers']}", f"order={spec['order']}",
           f"tasks=[{','.join(tasks)}]", *overrides, f"paths.outputs={out}"]
    print(f"variant {name}: {' '.join(f'{k}={v}' for k, v in spec['env'].items())}, "
          f"{spec['workers']} worker(s), {spec['order']} order", flush=True)
    res = subprocess.run(cmd, cwd=REPO, env=env, text=True, capture_output=True)
    if not results.is_file():
        raise RuntimeError(f"variant {name} wrote no results (exit {res.returncode}): "
                           + (res.stderr or res.stdout)[-2000:])
    return json.loads(results.read_text())


def _ran(state: str | None) -> str | None:
    # a stage found in a cache ran as surely as one computed (regress.compare's rule): a
    # warm reference against cold variants differs in no verdict
    return "ok" if state in ("computed", "cached") else state


def _verdicts(records: dict[str, dict]) -> dict[str, tuple]:
    return {n: (_ran(r.get("state")), r.get("status"), r.get("reason"))
            for n, r in records.items()}


def task_spread(ref: dict, runs: dict[str, dict], ignore: Sequence[str] = ()
                ) -> dict[str, Any]:
    """One task's record: the spread of each numeric figure over the variants, whether each
    variant with the pins on was bit-identical (as it must be; the others differ by design),
    and the verdicts (states, booleans, strings) a variant changed. Figures matching
    ``ignore`` (the timings) take no part."""
    spread: dict[str, float] = {}
    unstable: dict[str, dict[str, Any]] = {}
    identical: dict[str, bool] = {}
    for name, r in runs.items():
        same = True
        if _verdicts(r["records"]) != _verdicts(ref["records"]):
            same = False
            for n, rec in ref["records"].items():
                got = r["records"].get(n, {}).get("state")
                if _ran(got) != _ran(rec["state"]):
                    unstable.setdefault(f"{n}.state", {"reference": rec["state"]})[name] = got
        for key, want in ref["metrics"].items():
            if any(fnmatch.fnmatch(key, p) for p in ignore):
                continue
            have = r["metrics"].get(key)
            if numeric(want) and numeric(have):
                d = distance(have, want)
                same = same and d == 0.0
                spread[key] = max(spread.get(key, 0.0), d)
            elif have != want:
                same = False
                unstable.setdefault(key, {"reference": want})[name] = have
        if VARIANTS.get(name, {}).get("pinned", True):
            identical[name] = same
    for key, want in ref["metrics"].items():
        if numeric(want) and not any(fnmatch.fnmatch(key, p) for p in ignore):
            spread.setdefault(key, 0.0)
    return {"spread": {k: v for k, v in sorted(spread.items())},
            "unstable": unstable, "identical": identical}


def measure(tasks: Sequence[str], overrides: Sequence[str], names: Sequence[str],
            ref: dict[str, dict], work: Path, ignore: Sequence[str] = ()
            ) -> tuple[dict[str, dict], dict[str, dict]]:
    """Every variant in ``names`` over ``tasks``, each run into ``work/<variant>`` (its
    outputs and cache) with its results beside it as ``work/<variant>.json``: per task its
    record (:func:`task_spread`), and per variant what its workers computed with."""
    runs: dict[str, dict[str, dict]] = {}
    work.mkdir(parents=True, exist_ok=True)
    for name in names:
        runs[name] = run_variant(name, tasks, overrides, work)
    per_task = {t: task_spread(ref[t], {n: runs[n][t] for n in names if t in runs[n]}, ignore)
                for t in tasks if t in ref}
    envs = {n: {"spec": VARIANTS[n],
                "numerics": next((r.get("numerics") for r in runs[n].values()
                                  if r.get("numerics")), {})} for n in names}
    return per_task, envs
