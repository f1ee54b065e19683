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
