"""Other machines, emulated: two catalogue tasks end to end under environments another machine
would have. Where the pins hold (pipeline/numerics.py), every artifact is bit-identical to
this machine's; where a variant cannot be pinned (the pins off, a CPU without AVX2), every
figure stays within the spread the baselines store and every verdict is the baseline's."""
from __future__ import annotations

import fnmatch
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pipeline import numerics
from pipeline.regress import BASELINES, compare, shared_spec, with_shared
from tests.conftest import REPO

#: two cheap tasks of different objects and motions
TASKS = ("translate", "sphere_translate")
#: what moves with the wall clock, not with the numbers
TIMING = ("seconds", "*_seconds", "seconds_*", "real_time_factor")

PINNED = {
    # another BLAS kernel and BLAS threads asked for, one worker doing both tasks in turn in
    # the other order, another hash seed
    "blas_sandybridge_one_worker": (
        {"OPENBLAS_CORETYPE": "Sandybridge", "OPENBLAS_NUM_THREADS": "2",
         "PYTHONHASHSEED": "1"}, 1, "reverse"),
    # OpenBLAS's Zen kernels and more OpenMP threads asked for, numpy's AVX-512 switched off
    # as an AVX-512 machine is pinned
    "blas_zen_threads": (
        {"OPENBLAS_CORETYPE": "Zen", "OMP_NUM_THREADS": "2",
         "NPY_DISABLE_CPU_FEATURES": "AVX512_SPR"}, 2, "longest"),
}
#: a machine the pins cannot hold: no AVX2 (numpy's baseline loops, OpenBLAS's AVX kernels)
UNPINNED = ({"HANDDESIGN_NUMERICS": "native", "OPENBLAS_CORETYPE": "Sandybridge",
             "NPY_DISABLE_CPU_FEATURES": "X86_V3"}, 2, "reverse")

pytestmark = [pytest.mark.slow, pytest.mark.skipif(
    not ({"avx2", "fma"} <= numerics.cpu_flags() and numerics._is_x86()),
    reason="the pins hold on x86-64 with AVX2")]


def run(outputs: Path, env: dict[str, str], workers: int, order: str,
        name: str = "results") -> dict[str, dict]:
    outputs.mkdir(parents=True, exist_ok=True)
    results = outputs / f"{name}.json"
    res = subprocess.run([sys.executable, "-m", "pipeline.regress", f"tasks=[{','.join(TASKS)}]",
                          f"workers={workers}", f"order={order}", f"results={results}",
                          f"paths.outputs={outputs}"], cwd=REPO, env={**os.environ, **env},
                         capture_output=True, text=True, timeout=900)
    assert results.is_file(), res.stdout[-3000:] + res.stderr[-3000:]
    return json.loads(results.read_text())


def verdicts(result: dict) -> dict[str, tuple[str, str, str]]:
    """Each stage's outcome (a stage served from the cache is the one computed before)."""
    return {n: ("ok" if r["state"] in ("computed", "cached") else r["state"], r["status"],
                r["reason"]) for n, r in result["records"].items()}


def entries(result: dict) -> dict[str, Path]:
    manifest = json.loads((Path(result["run_dir"]) / "manifest.json").read_text())
    return {n: Path(s["path"]) for n, s in manifest["stages"].items() if s.get("path")}


def differences(a: Path, b: Path) -> list[str]:
    """What differs between two cache entries of one stage: every array of every .npz bit
    for bit, every metric but the timings, the hand's files byte for byte."""
    out = []
    for npz in sorted(p.name for p in a.glob("*.npz")):
        with np.load(a / npz, allow_pickle=False) as x, np.load(b / npz, allow_pickle=False) as y:
            if sorted(x.files) != sorted(y.files):
                out.append(f"{npz}: arrays {sorted(x.files)} vs {sorted(y.files)}")
                continue
            for k in x.files:
                u, v = x[k], y[k]
                if u.dtype != v.dtype or u.shape != v.shape or u.tobytes() != v.tobytes():
                    out.append(f"{npz}:{k}")
    ma, mb = (json.loads((p / "metrics.json").read_text()) for p in (a, b))
    for k in sorted(set(ma) | set(mb)):
        if not any(fnmatch.fnmatch(k, t) for t in TIMING) and ma.get(k) != mb.get(k):
            out.append(f"metrics.json:{k} {ma.get(k)!r} vs {mb.get(k)!r}")
    for name in ("hand.urdf", "hand.xml", "morphology.json"):
        if (a / name).is_file() and (a / name).read_bytes() != (b / name).read_bytes():
            out.append(name)
    return out


@pytest.fixture(scope="module")
def reference(catalogue_outputs) -> dict[str, dict]:
    """This machine, as the regression runs it (served from the regression's cache when it
    ran first)."""
    return run(catalogue_outputs, {}, 2, "longest", "reproducibility")


@pytest.mark.parametrize("variant", sorted(PINNED))
def test_where_the_pins_hold_every_artifact_is_bit_identical(variant, reference, tmp_path):
    env, workers, order = PINNED[variant]
    other = run(tmp_path, env, workers, order)
    for task in TASKS:
        ref, got = reference[task], other[task]
        assert got["numerics"]["reproducible"], got["numerics"]
        assert verdicts(got) == verdicts(ref)
        mine, theirs = entries(ref), entries(got)
        assert sorted(mine) == sorted(theirs) and len(mine) >= 7
        for stage in mine:
            # the same cache key (the kernels are the same), computed anew in another cache
            assert mine[stage].name == theirs[stage].name
            assert mine[stage] != theirs[stage]
            assert differences(mine[stage], theirs[stage]) == [], (task, stage)


def test_where_the_pins_cannot_hold_the_figures_stay_within_their_measured_spread(
        reference, tmp_path):
    env, workers, order = UNPINNED
    other = run(tmp_path, env, workers, order)
    shared = shared_spec(BASELINES)
    for task in TASKS:
        got = other[task]
        assert not got["numerics"]["reproducible"]
        baseline = with_shared(json.loads((BASELINES / f"{task}.json").read_text()), shared)
        assert "spread" in baseline, f"{task}: no measured spread"
        assert compare(got, baseline) == [], task
        # and it is another computation: keys apart from the pinned ones
        assert {p.name for p in entries(got).values()}.isdisjoint(
            {p.name for p in entries(reference[task]).values()})
