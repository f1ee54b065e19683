"""Multirun sweeps on Dask through the hydra launcher plugin (hydra/launcher=dask)."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.conftest import REPO, env_with, pipeline_args

pytestmark = pytest.mark.slow


def _computed(log: Path) -> list[str]:
    return [ln.split()[1] for ln in log.read_text().splitlines()]


def _sweep(outputs: Path, env: dict, *extra: str) -> subprocess.CompletedProcess:
    args = pipeline_args(outputs, "hydra/launcher=dask", "stage.b=1.0,2.0,3.0,4.0", *extra,
                         flags=("-m",))
    return subprocess.run(args, cwd=REPO, env=env, capture_output=True, text=True,
                          timeout=600)


def _check(outputs: Path, log: Path, res: subprocess.CompletedProcess) -> None:
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    done = _computed(log)
    assert done.count("a") == 1  # shared upstream computed once
    assert done.count("b") == 4 and done.count("c") == 4
    runs = sorted((outputs / "runs").iterdir())
    assert len(runs) == 4
    values = sorted(json.loads((r / "manifest.json").read_text())["ok"] for r in runs)
    assert values == [True] * 4


def test_local_cluster_sweep(tmp_path):
    outputs, log = tmp_path / "out", tmp_path / "log"
    res = _sweep(outputs, env_with(FIXTURE_LOG=str(log), FIXTURE_DELAY="a"),
                 "hydra.launcher.n_workers=2")
    _check(outputs, log, res)
    # the workers ran in two processes
    pids = {ln.split("pid=")[1] for ln in log.read_text().splitlines()}
    assert len(pids) == 2


def test_a_worker_lost_mid_sweep_loses_no_job(tmp_path):
    """The process computing one job's stage b dies (as a killed worker would); Dask runs the
    job again on a worker that is alive, and the sweep completes with every job correct."""
    outputs, log, mark = tmp_path / "out", tmp_path / "log", tmp_path / "died"
    res = _sweep(outputs, env_with(FIXTURE_LOG=str(log), FIXTURE_DIE="b",
                                   FIXTURE_DIE_MARK=str(mark)),
                 "hydra.launcher.n_workers=2")
    assert mark.exists()  # a worker did die
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    runs = sorted((outputs / "runs").iterdir())
    done = [json.loads((r / "manifest.json").read_text()) for r in runs]
    ok = [m for m in done if m["ok"]]
    assert len(ok) == 4  # the dead job's run directory is left incomplete, the rest are ok
    assert all(m["complete"] is False for m in done if not m["ok"])
    values = sorted(float(json.loads((Path(m["stages"]["c"]["path"]) / "metrics.json")
                                     .read_text())["value"]) for m in ok)
    assert values == [1.0 + b + 3.0 for b in (1.0, 2.0, 3.0, 4.0)]  # a + b + c


def test_sweep_on_an_existing_scheduler(tmp_path):
    outputs, log = tmp_path / "out", tmp_path / "log"
    env = env_with(FIXTURE_LOG=str(log), OMP_NUM_THREADS="1")
    sched_file = tmp_path / "scheduler.json"
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    sched = subprocess.Popen(dask + ["--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                     "--scheduler-file", str(sched_file)],
                             cwd=REPO, env=env, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL, start_new_session=True)
    worker = None
    try:
        deadline = time.time() + 60
        info = None
        while info is None:  # the file appears before the scheduler has finished writing it
            assert time.time() < deadline, "scheduler did not start"
            try:
                info = json.loads(sched_file.read_text())
            except (FileNotFoundError, json.JSONDecodeError):
                time.sleep(0.1)
        address = info["address"]
        assert address.startswith("tcp://127.0.0.1:")
        worker = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker",
                                   address, "--nthreads", "1", "--nworkers", "2",
                                   "--no-dashboard", "--host", "127.0.0.1"],
                                  cwd=REPO, env=env, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL, start_new_session=True)
        from distributed import Client

        with Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=60)
        res = _sweep(outputs, env, f"hydra.launcher.address={address}")
        _check(outputs, log, res)
    finally:
        for p in (worker, sched):
            if p is not None and p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
                try:
                    p.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    os.killpg(p.pid, signal.SIGKILL)


def _optuna(outputs: Path, trials: int, *extra: str) -> subprocess.CompletedProcess:
    """An Optuna study of ``trials`` trials over stage.b, two at a time on the local cluster,
    minimising c's value (a + b + c)."""
    args = pipeline_args(outputs, "hydra/sweeper=optuna", "hydra/launcher=dask",
                         f"hydra.sweeper.n_trials={trials}", "hydra.sweeper.n_jobs=2",
                         "hydra.sweeper.sampler.seed=0",
                         "hydra.sweeper.params.stage.b=interval(1.0,4.0)", "objective=c.value",
                         "hydra.launcher.progress=false", *extra, flags=("-m",))
    return subprocess.run(args, cwd=REPO, env=env_with(), capture_output=True, text=True,
                          timeout=600)


def _study(outputs: Path) -> dict:
    import yaml

    (found,) = (outputs / "multirun").glob("*/optimization_results.yaml")
    return yaml.safe_load(found.read_text())


def test_failed_trials_do_not_end_an_optuna_sweep(tmp_path):
    """Every trial's stage c fails: each is told the worst value (+inf when minimising) and
    the study completes, where NaN would count as a failed trial and end it."""
    outputs = tmp_path / "out"
    res = _optuna(outputs, 2, "stage.fail=c")
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    assert res.stdout.count("objective c.value = inf (worst value: stage c failed)") == 2
    assert _study(outputs)["best_value"] == float("inf")


def test_an_optuna_sweep_over_a_synthesis_weight_on_dask(tmp_path, catalogue_outputs):
    """The real thing, small: four trials of the synthesis weight jacNull on sphere_translate
    under profile=ci with a third of synthesis's iterations, asked for at once and run two at a
    time on the local cluster's two workers, minimising the designed hand's worst
    controllability ratio. The floating plan
    all trials share is computed once at most (the catalogue's cache may hold it)."""
    import yaml

    outputs = tmp_path / "out"
    args = [sys.executable, "-m", "pipeline", "-m", f"paths.outputs={outputs}",
            f"cache.dir={catalogue_outputs / 'cache'}", "profile.synthesis.iteration_scale=0.3",
            "hydra/sweeper=optuna", "hydra/launcher=dask", "hydra.sweeper.n_trials=4",
            "hydra.sweeper.n_jobs=4", "hydra.sweeper.sampler.seed=0",
            "hydra.sweeper.params.stage.synthesis.weights.jacNull=interval(1.0,100.0)",
            "task=sphere_translate", "profile=ci", "until=synthesis",
            "objective=synthesis.controllability_max", "hydra.launcher.progress=false"]
    res = subprocess.run(args, cwd=REPO, env=env_with(), capture_output=True, text=True,
                         timeout=600)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    runs = sorted((outputs / "runs").iterdir())
    assert len(runs) == 4
    tried, values, floating = [], [], set()
    for run in runs:
        cfg = yaml.safe_load((run / "config.yaml").read_text())
        tried.append(cfg["stage"]["synthesis"]["weights"]["jacNull"])
        manifest = json.loads((run / "manifest.json").read_text())
        floating.add(manifest["stages"]["floating"]["key"])
        metrics = Path(manifest["stages"]["synthesis"]["path"]) / "metrics.json"
        values.append(float(json.loads(metrics.read_text())["controllability_max"]))
    assert len(set(tried)) == 4 and all(1.0 <= w <= 100.0 for w in tried)
    assert len(floating) == 1
    states = [json.loads((r / "manifest.json").read_text())["stages"]["floating"]["state"]
              for r in runs]
    assert states.count("computed") <= 1, states
    # each job reported its value, through the job's log on its worker
    assert res.stdout.count("objective synthesis.controllability_max = ") == 4, res.stdout
    (found,) = (outputs / "multirun").glob("*/optimization_results.yaml")
    study = yaml.safe_load(found.read_text())
    best = values.index(min(values))
    assert study["best_value"] == pytest.approx(values[best], rel=1e-12)
    assert study["best_params"]["stage.synthesis.weights.jacNull"] == pytest.approx(
        tried[best], rel=1e-12)
