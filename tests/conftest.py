"""Shared helpers: run the pipeline CLI in a subprocess against a temporary outputs dir."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import pytest

import pipeline  # noqa: F401  (first: pins the numerics before anything loads numpy)

REPO = Path(__file__).resolve().parent.parent
TEST_CONF = REPO / "tests" / "conf"


def env_with(**extra: str) -> dict[str, str]:
    env = dict(os.environ)
    env["PIPELINE_STAGE_PACKAGES"] = "tests.fixture_stages"
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    env.update(extra)
    return env


def assert_bad_input(res: subprocess.CompletedProcess, key: str, outputs: Path) -> None:
    """Bad input's contract: exit code 2, one line on stderr naming ``key``, nothing in
    ``outputs``."""
    assert res.returncode == 2, res.stdout + res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"config error: {key}"), res.stderr
    assert not outputs.exists()


def pipeline_args(outputs: Path, *args: str, fixture: bool = True,
                  flags: tuple[str, ...] = ()) -> list[str]:
    """The CLI call; Hydra's flags (``-m``, ``--cfg job``) must precede the overrides."""
    base = [sys.executable, "-m", "pipeline", *flags, f"paths.outputs={outputs}"]
    if fixture:
        base += [f"hydra.searchpath=[file://{TEST_CONF}]", "pipeline=fixture"]
    return base + list(args)


def run_pipeline_cli(outputs: Path, *args: str, fixture: bool = True, env: dict | None = None,
                     timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(pipeline_args(outputs, *args, fixture=fixture), cwd=REPO,
                          env=env or env_with(), capture_output=True, text=True,
                          timeout=timeout)


@contextmanager
def started(outputs: Path, env: dict, mark: Path, *args: str,
            timeout: float = 60) -> Iterator[subprocess.Popen]:
    """A fixture-DAG run in its own process group, yielded once its stage has written
    ``mark``; killed (SIGKILL, the whole group) on the way out if it is still running."""
    proc = subprocess.Popen(pipeline_args(outputs, *args), cwd=REPO, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)
    try:
        deadline = time.time() + timeout
        while not mark.exists():
            assert proc.poll() is None, proc.communicate()
            assert time.time() < deadline, "the stage never reached its mark"
            time.sleep(0.02)
        yield proc
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=30)


def stage_states(stdout: str) -> dict[str, str]:
    """{stage: computed|cached|failed|skipped} from the per-stage lines."""
    out = {}
    for line in stdout.splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[1] in ("computed", "cached", "failed", "skipped"):
            out[parts[0]] = parts[1]
    return out


@pytest.fixture
def outputs(tmp_path: Path) -> Path:
    return tmp_path / "outputs"


@pytest.fixture(scope="session")
def catalogue_outputs(tmp_path_factory) -> Path:
    """One outputs directory for every test that runs catalogue tasks under profile=ci, so
    that a stage any of them computed is a cache hit for the others (the regression runs
    first and computes the catalogue)."""
    return tmp_path_factory.mktemp("catalogue")


#: runs ``pipeline.app.entry`` (what ``python -m pipeline`` runs) once per argument list, in
#: one process, each call's stdout, stderr and exit code captured apart
_BATCH = r"""
import contextlib, io, json, sys, traceback
from pipeline.app import entry
cases = json.loads(open(sys.argv[1]).read())
out = []
for args in cases:
    o, e = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(o), contextlib.redirect_stderr(e):
        try:
            code = entry(args)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
        except BaseException:
            traceback.print_exc()
            code = -1
    out.append({"code": code, "stdout": o.getvalue(), "stderr": e.getvalue()})
open(sys.argv[2], "w").write(json.dumps(out))
"""


def cli_batch(cases: list[list[str]], work: Path, timeout: float = 600, processes: int = 2
              ) -> list[subprocess.CompletedProcess]:
    """The command line for many argument lists at the cost of a few interpreter starts: each
    list goes through the same entry point as ``python -m pipeline <args>`` (the exit code is
    what the process would exit with), the lists shared over ``processes`` interpreters
    running at once. For bad input, which stops before anything runs."""
    import json

    work.mkdir(parents=True, exist_ok=True)
    parts = [list(range(i, len(cases), processes)) for i in range(min(processes, len(cases)))]
    procs = []
    for k, part in enumerate(parts):
        (work / f"cases{k}.json").write_text(json.dumps([cases[i] for i in part]))
        procs.append(subprocess.Popen([sys.executable, "-c", _BATCH, str(work / f"cases{k}.json"),
                                       str(work / f"results{k}.json")], cwd=REPO,
                                      env=env_with(), stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE, text=True))
    out: list[subprocess.CompletedProcess | None] = [None] * len(cases)
    for k, (part, proc) in enumerate(zip(parts, procs)):
        _, err = proc.communicate(timeout=timeout)
        assert proc.returncode == 0, err[-3000:]
        for i, r in zip(part, json.loads((work / f"results{k}.json").read_text())):
            out[i] = subprocess.CompletedProcess(cases[i], r["code"], r["stdout"], r["stderr"])
    return out  # type: ignore[return-value]
