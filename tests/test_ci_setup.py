"""``.ci/setup`` refuses an unsupported or missing Python in one line, before it makes
anything, and reads the supported releases from ``pyproject.toml``."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import REPO

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    tomllib = pytest.importorskip("tomli")


def _fake_python(where: Path, major: int, minor: int) -> Path:
    """An executable that answers .ci/setup's questions as Python major.minor would."""
    exe = where / f"python{major}.{minor}"
    exe.write_text(f"#!/bin/sh\necho '{major} {minor}'\n")
    exe.chmod(0o755)
    return exe


def _setup(tmp_path: Path, python: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHON": python, "VENV": str(tmp_path / "venv")}
    return subprocess.run(["bash", str(REPO / ".ci" / "setup")], env=env, capture_output=True,
                          text=True, timeout=60)


@pytest.mark.parametrize("release", [(3, 9), (2, 7), (3, 15)])
def test_an_unsupported_python_gets_one_line_and_nothing_is_made(tmp_path, release):
    res = _setup(tmp_path, str(_fake_python(tmp_path, *release)))
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert f"Python {release[0]}.{release[1]}" in lines[0] and "not supported" in lines[0]
    assert "3.10 to 3.14" in lines[0] and "PYTHON=" in lines[0]
    assert not (tmp_path / "venv").exists() and res.stdout == ""


def test_a_python_that_does_not_run_gets_one_line(tmp_path):
    res = _setup(tmp_path, str(tmp_path / "no" / "python3.12"))
    assert res.returncode == 2
    (line,) = res.stderr.strip().splitlines()
    assert "no Python" in line and "3.10 to 3.14" in line
    assert not (tmp_path / "venv").exists()


def test_the_supported_range_is_requires_python():
    spec = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["requires-python"]
    out = subprocess.run(["bash", "-c", "source .ci/pythons.sh && supported_range"], cwd=REPO,
                         capture_output=True, text=True, check=True).stdout.split()
    lo, hi = map(int, out)
    assert spec == f">=3.{lo},<3.{hi}"
    # the classifiers name each supported release
    classifiers = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["classifiers"]
    for minor in range(lo, hi):
        assert f"Programming Language :: Python :: 3.{minor}" in classifiers
    assert f"Programming Language :: Python :: 3.{hi}" not in classifiers
    # and this interpreter is one of them
    assert lo <= sys.version_info[1] < hi
