"""The engine on test-only fixture stages: caching, invalidation, atomicity, locking."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from tests.conftest import (REPO, env_with, pipeline_args, run_pipeline_cli, stage_states,
                            started)


def computed(log: Path) -> list[str]:
    return [ln.split()[1] for ln in log.read_text().splitlines()] if log.exists() else []


def entries(outputs: Path, stage: str) -> list[Path]:
    d = outputs / "cache" / stage
    return sorted(p for p in d.iterdir() if p.is_dir()) if d.is_dir() else []


def test_rerun_is_all_cached(outputs, tmp_path):
    log = tmp_path / "log"
    env = env_with(FIXTURE_LOG=str(log))
    first = run_pipeline_cli(outputs, env=env)
    assert first.returncode == 0, first.stderr
    assert stage_states(first.stdout) == {"a": "computed", "b": "computed", "c": "computed"}
    second = run_pipeline_cli(outputs, env=env)
    assert second.returncode == 0, second.stderr
    assert stage_states(second.stdout) == {"a": "cached", "b": "cached", "c": "cached"}
    assert computed(log) == ["a", "b", "c"]
    # the run directory records both, with links to the entries
    assert len(list((outputs / "runs").iterdir())) == 2
    run = Path(second.stdout.split("run directory: ")[1].split()[0])
    manifest = json.loads((run / "manifest.json").read_text())
    assert {n: s["state"] for n, s in manifest["stages"].items()} == {
        "a": "cached", "b": "cached", "c": "cached"}
    assert (run / "b").resolve() == Path(manifest["stages"]["b"]["path"]).resolve()
    assert (run / "config.yaml").is_file()


def test_changing_a_node_recomputes_that_stage_and_downstream_only(outputs, tmp_path):
    log = tmp_path / "log"
    env = env_with(FIXTURE_LOG=str(log))
    assert run_pipeline_cli(outputs, env=env).returncode == 0
    res = run_pipeline_cli(outputs, "stage.b=5.0", env=env)
    assert res.returncode == 0, res.stderr
    assert stage_states(res.stdout) == {"a": "cached", "b": "computed", "c": "computed"}
    # a node that only c reads leaves a and b alone
    res = run_pipeline_cli(outputs, "stage.b=5.0", "stage.c=7.0", env=env)
    assert stage_states(res.stdout) == {"a": "cached", "b": "cached", "c": "computed"}
    assert computed(log) == ["a", "b", "c", "b", "c", "c"]
    assert len(entries(outputs, "a")) == 1 and len(entries(outputs, "b")) == 2


def test_force_recomputes(outputs, tmp_path):
    log = tmp_path / "log"
    env = env_with(FIXTURE_LOG=str(log))
    assert run_pipeline_cli(outputs, env=env).returncode == 0
    res = run_pipeline_cli(outputs, "force=[a]", env=env)
    assert stage_states(res.stdout) == {"a": "computed", "b": "cached", "c": "cached"}
    res = run_pipeline_cli(outputs, "force=[all]", env=env)
    assert stage_states(res.stdout) == {"a": "computed", "b": "computed", "c": "computed"}
    assert computed(log) == ["a", "b", "c", "a", "a", "b", "c"]


def test_selection_until_and_stages(outputs):
    res = run_pipeline_cli(outputs, "until=b")
    assert stage_states(res.stdout) == {"a": "computed", "b": "computed"}
    res = run_pipeline_cli(outputs, "stages=[a]")
    assert stage_states(res.stdout) == {"a": "cached"}


def test_sigkill_while_writing_leaves_no_entry(outputs, tmp_path):
    mark = tmp_path / "mark"
    env = env_with(FIXTURE_SLEEP="b", FIXTURE_MARK=str(mark))
    with started(outputs, env, mark):
        pass  # b is writing: the group is killed here
    assert len(entries(outputs, "a")) == 1
    assert entries(outputs, "b") == []  # the half-written entry never appeared
    res = run_pipeline_cli(outputs)
    assert res.returncode == 0, res.stderr
    assert stage_states(res.stdout) == {"a": "cached", "b": "computed", "c": "computed"}


def test_flipped_bytes_are_detected_and_recomputed(outputs, tmp_path):
    log = tmp_path / "log"
    env = env_with(FIXTURE_LOG=str(log))
    assert run_pipeline_cli(outputs, env=env).returncode == 0
    (entry,) = entries(outputs, "b")
    target = entry / "b.txt"
    data = bytearray(target.read_bytes())
    data[0] ^= 0xFF
    target.write_bytes(bytes(data))
    res = run_pipeline_cli(outputs, env=env)
    assert res.returncode == 0, res.stderr
    assert "WARNING: cache entry" in res.stderr and "corrupt" in res.stderr
    assert stage_states(res.stdout) == {"a": "cached", "b": "computed", "c": "cached"}
    assert (entry / "b.txt").read_text() == "b = 3.0\n"


def test_two_processes_compute_a_key_once(outputs, tmp_path):
    log = tmp_path / "log"
    env = env_with(FIXTURE_LOG=str(log), FIXTURE_DELAY="a")
    procs = [subprocess.Popen(pipeline_args(outputs), cwd=REPO, env=env, text=True,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE)
             for _ in range(2)]
    outs = [p.communicate(timeout=120) for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    assert computed(log).count("a") == 1
    states = sorted(stage_states(o[0])["a"] for o in outs)
    assert states == ["cached", "computed"]


def test_failed_stage_is_recorded_not_cached(outputs):
    res = run_pipeline_cli(outputs, "stage.fail=b")
    assert res.returncode == 1
    assert stage_states(res.stdout) == {"a": "computed", "b": "failed", "c": "skipped"}
    assert "b did not converge" in res.stderr
    assert entries(outputs, "b") == []
    (run,) = sorted((outputs / "runs").iterdir())
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["ok"] is False
    assert manifest["stages"]["b"]["state"] == "failed"
    kept = run / "failed" / "b" / "metrics.json"
    assert json.loads(kept.read_text())["status"] == "failed"  # nothing lost
    # fixing the input computes b and c normally
    res = run_pipeline_cli(outputs)
    assert stage_states(res.stdout) == {"a": "cached", "b": "computed", "c": "computed"}


def test_short_result_is_cached_and_used_downstream(outputs):
    res = run_pipeline_cli(outputs, "stage.short=b")
    assert res.returncode == 0, res.stderr
    assert stage_states(res.stdout) == {"a": "computed", "b": "computed", "c": "computed"}
    line = next(ln for ln in res.stdout.splitlines() if ln.startswith("b "))
    assert "short" in line and "b is short" in line
    assert len(entries(outputs, "b")) == 1
    res = run_pipeline_cli(outputs, "stage.short=b")
    assert stage_states(res.stdout) == {"a": "cached", "b": "cached", "c": "cached"}


def test_callables_outside_allowed_packages_are_refused(outputs):
    env = env_with()
    env["PIPELINE_STAGE_PACKAGES"] = ""
    res = run_pipeline_cli(outputs, env=env)
    assert res.returncode == 2
    assert res.stderr.strip().startswith("config error: pipeline.stages.a._target_")
    assert not outputs.exists()


def test_cache_list_and_prune(outputs):
    assert run_pipeline_cli(outputs).returncode == 0
    cache = outputs / "cache"
    import sys

    lst = subprocess.run([sys.executable, "-m", "pipeline.cache", "--dir", str(cache), "list"],
                         cwd=REPO, capture_output=True, text=True)
    assert lst.returncode == 0 and "3 entries" in lst.stdout
    pr = subprocess.run([sys.executable, "-m", "pipeline.cache", "--dir", str(cache), "prune",
                         "--stage", "c"], cwd=REPO, capture_output=True, text=True)
    assert pr.returncode == 0 and "1 entries removed" in pr.stdout
    assert entries(outputs, "c") == [] and len(entries(outputs, "a")) == 1


@pytest.mark.parametrize("bad", ["pipeline.stages.a.needs=[zzz]"])
def test_bad_dag_is_refused(outputs, bad):
    res = run_pipeline_cli(outputs, bad)
    assert res.returncode == 2
    assert "pipeline.stages.a.needs" in res.stderr


def test_a_stage_computes_on_one_blas_thread_wherever_it_runs(tmp_path):
    """Threaded BLAS sums round differently; a stage runs with BLAS on one thread, as on a
    Dask worker, so that a plain run stores the numbers a worker would under the same key."""
    from types import SimpleNamespace

    import numpy  # noqa: F401  (both BLAS libraries loaded before the caller's limit)
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_info, threadpool_limits

    from pipeline.runner import _compute

    def blas_threads() -> dict[str, int]:
        return {i["filepath"]: i["num_threads"] for i in threadpool_info()
                if i["user_api"] == "blas"}

    with threadpool_limits(limits=2, user_api="blas"):
        outside = blas_threads()
        metrics, reason = _compute(None, lambda ctx: {"threads": blas_threads()},
                                   SimpleNamespace(out=tmp_path))
        after = blas_threads()
    # a BLAS that ignores limits altogether (scs bundles one, loaded once cvxpy is) says
    # nothing about the stage's; numpy's and scipy's obey them
    obeying = [lib for lib, n in outside.items() if n == 2]
    assert reason is None and len(obeying) >= 1 and after == outside
    assert {metrics["threads"][lib] for lib in obeying} == {1}
