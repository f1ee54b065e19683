"""The regression over the whole catalogue under profile=ci, and its comparison logic."""
from __future__ import annotations

import json
import multiprocessing
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor

import pytest

from pipeline.regress import compare
from tests.conftest import REPO
from tests.mcap_check import validate_mcap


def test_compare_flags_out_of_tolerance_missing_and_flipped_metrics():
    baseline = {"metrics": {"s.x": 1.0, "s.ok": True, "s.n": 10, "s.seconds": 3.0},
                "tolerances": {"default": {"rel": 0.01, "abs": 0.0}, "s.n": {"abs": 1}},
                "ignore": ["*.seconds"]}
    ok = {"ok": True, "metrics": {"s.x": 1.005, "s.ok": True, "s.n": 11, "s.seconds": 9.0}}
    assert compare(ok, baseline) == []
    bad = {"ok": True, "metrics": {"s.x": 1.02, "s.ok": False}}
    problems = compare(bad, baseline)
    assert len(problems) == 3  # x out of tolerance, ok flipped, n missing
    failed = {"ok": False, "error": "", "metrics": {},
              "records": {"s": {"state": "failed", "reason": "did not converge"}}}
    assert compare(failed, baseline) == ["s: failed (did not converge)"]
    # a failure the baseline records is a known shortfall; the other stages still compare
    known = {**baseline, "states": {"m": "ok", "s": "failed"}, "metrics": {"m.x": 2.0}}
    part = {"ok": False, "error": "", "metrics": {"m.x": 2.0},
            "records": {"m": {"state": "computed", "reason": ""},
                        "s": {"state": "failed", "reason": "did not converge"}}}
    assert compare(part, known) == []
    assert compare({**part, "metrics": {"m.x": 3.0}}, known) != []
    assert compare({**part, "records": {**part["records"], "s": {"state": "skipped",
                                                                "reason": ""}}}, known) != []
    assert compare(ok, None) == ["no baseline (run with update=true)"]


@pytest.mark.slow
# the whole catalogue, cold, on two workers: about 13 minutes here, over the suite's
# default limit for one test
@pytest.mark.timeout(1800)
def test_catalogue_regression_passes(catalogue_outputs):
    res = subprocess.run([sys.executable, "-m", "pipeline.regress",
                          f"paths.outputs={catalogue_outputs}"], cwd=REPO,
                         capture_output=True, text=True, timeout=1500)
    print(res.stdout[-5000:])
    assert res.returncode == 0, res.stdout[-5000:] + res.stderr[-3000:]
    assert " 0 failed" in res.stdout


@pytest.mark.slow
def test_every_catalogue_replay_follows_the_official_schemas(catalogue_outputs):
    """Every MCAP the regression wrote (it runs just before, into the same outputs): each
    message against Foxglove's official schemas, each hand's /tf tree against its URDF. Run
    alone, one task fills the outputs first, so the walk is never over no file."""
    if not any(catalogue_outputs.rglob("*.mcap")):
        res = subprocess.run([sys.executable, "-m", "pipeline", "task=sphere_translate",
                              "profile=ci", f"paths.outputs={catalogue_outputs}"], cwd=REPO,
                             capture_output=True, text=True, timeout=600)
        assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    # the run directories link to the cache's entries: each file once
    paths = sorted({p.resolve() for p in catalogue_outputs.rglob("*.mcap")})
    with ProcessPoolExecutor(max_workers=2,
                             mp_context=multiprocessing.get_context("spawn")) as pool:
        reports = list(pool.map(validate_mcap, paths, chunksize=8))
    hands = [r for r in reports if "/joint_states" in r.topics]
    print(f"{len(reports)} replays valid, {len(hands)} with a hand's URDF tree")
    assert hands and all(r.depth >= 3 for r in hands)


def test_the_longest_tasks_start_first(tmp_path):
    from pipeline.regress import longest_first

    for name, sec in (("a", 3.0), ("b", 40.0), ("c", 12.5)):
        (tmp_path / f"{name}.json").write_text(json.dumps({"metrics": {}, "seconds": sec}))
    (tmp_path / "d.json").write_text(json.dumps({"metrics": {}}))  # never timed
    assert longest_first(["a", "b", "c", "d", "e"], tmp_path) == ["d", "e", "b", "c", "a"]


def test_a_baseline_keeps_its_time_when_the_run_was_served_from_the_cache(tmp_path):
    from pipeline.regress import write_baseline

    path = tmp_path / "t.json"
    computed = {"task": "t", "metrics": {"s.x": 1.0}, "seconds": 42.0,
                "records": {"s": {"state": "computed", "reason": ""}}}
    write_baseline(computed, path, {})
    assert json.loads(path.read_text())["seconds"] == 42.0
    cached = {**computed, "seconds": 0.4, "records": {"s": {"state": "cached", "reason": ""}}}
    write_baseline(cached, path, {})
    assert json.loads(path.read_text())["seconds"] == 42.0
    write_baseline({**computed, "seconds": 30.0}, path, {})
    assert json.loads(path.read_text())["seconds"] == 30.0


def test_a_measured_spread_is_each_figures_tolerance_and_verdicts_stay_exact():
    baseline = {"metrics": {"s.x": 1.0, "s.y": 2.0, "s.ok": True, "s.status": "ok"},
                "spread": {"s.x": 0.1, "s.y": 0.0}, "ignore": []}
    run = {"ok": True, "metrics": {"s.x": 1.09, "s.y": 2.0, "s.ok": True, "s.status": "ok"}}
    assert compare(run, baseline) == []
    # beyond its spread; a spread of 0 is bit for bit
    out = compare({**run, "metrics": {**run["metrics"], "s.x": 1.11,
                                      "s.y": 2.0 + 4e-16}}, baseline)
    assert len(out) == 2 and all("beyond its measured spread" in p for p in out)
    # a verdict flipped fails whatever the spreads
    assert compare({**run, "metrics": {**run["metrics"], "s.ok": False}}, baseline) != []
    assert compare({**run, "metrics": {**run["metrics"], "s.status": "short"}}, baseline) != []


def test_the_spread_is_the_largest_distance_from_the_reference_over_the_variants():
    from pipeline.spread import task_spread

    rec = {"s": {"state": "computed", "status": "ok", "reason": ""}}
    ref = {"metrics": {"s.x": 1.0, "s.n": 3, "s.ok": True}, "records": rec}
    same = {"metrics": dict(ref["metrics"]), "records": rec}
    moved = {"metrics": {"s.x": 0.7, "s.n": 4, "s.ok": False}, "records": rec}
    out = task_spread(ref, {"pinned": same, "native": moved,
                            "other": {"metrics": {"s.x": 1.2, "s.n": 3, "s.ok": True},
                                      "records": rec}})
    assert out["spread"] == {"s.n": 1.0, "s.x": pytest.approx(0.3)}
    assert out["identical"] == {"pinned": True, "native": False, "other": False}
    # timings take no part; a variant with the pins off is not judged for identity
    timed = {"metrics": {**ref["metrics"], "s.seconds": 2.0}, "records": rec}
    only = task_spread({**ref, "metrics": {**ref["metrics"], "s.seconds": 1.0}},
                       {"pinned_other_machine": timed, "native_no_avx2": timed},
                       ignore=["*.seconds"])
    assert only["identical"] == {"pinned_other_machine": True}
    assert "s.seconds" not in only["spread"]
    assert out["unstable"] == {"s.ok": {"reference": True, "native": False}}
    # a stage found in the reference's cache ran as the variant's computed one did
    warm = {"s": {**rec["s"], "state": "cached"}}
    assert task_spread({**ref, "records": warm}, {"pinned": same})["identical"] == \
        {"pinned": True}
    failed = {"metrics": {"s.x": 1.0}, "records": {"s": {**rec["s"], "state": "failed"}}}
    out = task_spread(ref, {"broken": failed})
    assert out["unstable"]["s.state"] == {"reference": "computed", "broken": "failed"}
    assert out["unstable"]["s.n"] == {"reference": 3, "broken": None}


def test_a_failure_says_how_todays_environment_differs_from_the_baselines():
    from pipeline.regress import environment_differences

    base = {"numpy_simd": ["X86_V3"], "blas": [{"core": "Haswell"}], "mode": "pinned",
            "libraries": {"numpy": "2.4.6", "scipy": "1.17.1"}}
    assert environment_differences(base, dict(base)) == []
    other = {**base, "numpy_simd": ["X86_V3", "X86_V4"], "blas": [{"core": "SkylakeX"}],
             "libraries": {"numpy": "2.4.7", "scipy": "1.17.1"}}
    out = environment_differences(other, base)
    assert len(out) == 3 and any("SkylakeX" in d for d in out) and any("2.4.7" in d for d in out)
    assert environment_differences(base, None) == ["no environment recorded"]


def test_a_baseline_records_its_environment_and_the_measured_spread(tmp_path):
    from pipeline.regress import write_baseline

    path = tmp_path / "t.json"
    result = {"task": "t", "metrics": {"s.x": 1.0, "s.seconds": 2.0}, "seconds": 3.0,
              "records": {"s": {"state": "computed", "reason": ""}},
              "environment": {"mode": "pinned", "numpy_simd": ["X86_V3"]}}
    write_baseline(result, path, {}, {"spread": {"s.x": 0.5, "s.seconds": 1.0},
                                      "identical": {"v": False}, "unstable": {}})
    data = json.loads(path.read_text())
    assert data["environment"]["numpy_simd"] == ["X86_V3"]
    assert data["spread"] == {"s.x": 0.5}  # timings are never compared
    assert data["variants"] == {"identical": {"v": False}, "unstable": {}}
    write_baseline(result, path, {})  # without variants: no spread (the fallback applies)
    assert "spread" not in json.loads(path.read_text())


def test_variants_and_order_are_checked():
    from pipeline.regress import parse_args
    from pipeline.spread import VARIANTS

    assert parse_args(["variants=all"])[0]["variants"] == list(VARIANTS)
    with pytest.raises(SystemExit, match="variants: allowed"):
        parse_args(["variants=[fast]"])
    with pytest.raises(SystemExit, match="order: allowed"):
        parse_args(["order=random"])
