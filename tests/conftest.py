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

REPO = Path(__file__).resolve().parent.parent
TEST_CONF = REPO / "tests" / "conf"


def env_with(**extra: str) -> dict[str, str]:
    env = dict(os.environ)
    env["PIPELINE_STAGE_PACKAGES"] = "tests.fixture_stages"
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    env.update(extra)
    return env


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
