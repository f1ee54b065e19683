"""The built wheel, installed into a fresh virtual environment outside the checkout, runs.

The environment borrows the test environment's installed dependencies through a ``.pth`` line
(installing open3d, MuJoCo and pinocchio again would take a minute); ``pip check`` then
confirms that the wheel's declared requirements are all met there, and nothing of the checkout
is importable: the package, its configs and its meshes come from the wheel alone.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

from tests.conftest import REPO

pytestmark = [pytest.mark.slow, pytest.mark.smoke]

#: what the checkout holds that is not source
_NOT_SOURCE = shutil.ignore_patterns(".git", ".venv", ".venv-*", "outputs", "multirun", "build",
                                     "dist", "__pycache__", "*.egg-info", ".pytest_cache")


def _env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "PIPELINE_STAGE_PACKAGES", "VIRTUAL_ENV")}
    env["PYTHONNOUSERSITE"] = "1"
    return env


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The venv's bin directory, with the wheel built from a copy of the sources installed."""
    root = tmp_path_factory.mktemp("package")
    src = root / "src"
    shutil.copytree(REPO, src, ignore=_NOT_SOURCE)
    res = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w",
                          str(root / "dist"), str(src)], capture_output=True, text=True,
                         timeout=300, env=_env())
    assert res.returncode == 0, res.stderr[-2000:]
    (wheel,) = (root / "dist").glob("handdesign-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    for want in ("pipeline/conf/config.yaml", "pipeline/conf/task/vertical_flip.yaml",
                 "pipeline/conf/object/meshes/sphere_r40mm.ply",
                 "hydra_plugins/dask_launcher/dask_launcher.py"):
        assert want in names, want
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names)
    meta = zipfile.ZipFile(wheel).read(next(n for n in names if n.endswith("/METADATA")))
    assert b"License-Expression: MIT" in meta
    entry = zipfile.ZipFile(wheel).read(next(n for n in names if n.endswith("entry_points.txt")))
    assert b"handdesign = pipeline.app:main" in entry

    venv = root / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True,
                   timeout=120)
    py = venv / "bin" / "python"
    purelib = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()"
                              "['purelib'])"], capture_output=True, text=True,
                             check=True).stdout.strip()
    here = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    Path(purelib, "borrowed_dependencies.pth").write_text("\n".join(sorted(here)) + "\n")
    res = subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", str(wheel)],
                         capture_output=True, text=True, timeout=300, env=_env())
    assert res.returncode == 0, res.stderr[-2000:]
    res = subprocess.run([str(py), "-m", "pip", "check"], capture_output=True, text=True,
                         timeout=120, env=_env())
    assert res.returncode == 0, res.stdout + res.stderr
    return venv / "bin"


def test_the_installed_package_runs_outside_the_checkout(installed: Path, tmp_path: Path) -> None:
    where = subprocess.run([str(installed / "python"), "-c",
                            "import pipeline, stages; print(pipeline.__file__); "
                            "print(stages.__file__)"], cwd=tmp_path, env=_env(),
                           capture_output=True, text=True, check=True).stdout.split()
    for path in where:
        assert Path(path).is_relative_to(installed.parent), path
        assert not Path(path).is_relative_to(REPO), path

    outputs = tmp_path / "outputs"
    res = subprocess.run([str(installed / "handdesign"), "task=sphere_translate", "profile=ci",
                          "until=floating", f"paths.outputs={outputs}"], cwd=tmp_path,
                         env=_env(), capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    (run,) = (outputs / "runs").iterdir()
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["ok"] and manifest["complete"]
    assert set(manifest["stages"]) == {"motion", "contacts", "floating"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["outputs"]  # nothing else written

    # a bad value is refused as in a checkout: the allowed options come from the wheel's conf
    res = subprocess.run([str(installed / "python"), "-m", "pipeline", "task=no_such_task",
                          f"paths.outputs={tmp_path / 'bad'}"], cwd=tmp_path, env=_env(),
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 2
    assert "vertical_flip" in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "bad").exists()


def test_shell_completion_of_the_console_script(installed: Path, tmp_path: Path) -> None:
    script = subprocess.run([str(installed / "handdesign"), "--shell-completion",
                             "install=bash"], cwd=tmp_path, env=_env(), capture_output=True,
                            text=True, timeout=300, check=True).stdout
    assert "complete" in script and "handdesign" in script
    line = "handdesign task=sphere_tr"
    env = {**_env(), "COMP_LINE": line, "COMP_POINT": str(len(line))}
    got = subprocess.run([str(installed / "handdesign"), "-sc", "query=bash"], cwd=tmp_path,
                         env=env, capture_output=True, text=True, timeout=300, check=True)
    assert got.stdout.split() == ["task=sphere_translate"], got.stdout
    line = "handdesign hand="
    env = {**_env(), "COMP_LINE": line, "COMP_POINT": str(len(line))}
    got = subprocess.run([str(installed / "handdesign"), "-sc", "query=bash"], cwd=tmp_path,
                         env=env, capture_output=True, text=True, timeout=300, check=True)
    assert {"hand=designed", "hand=dlr2", "hand=karlsruhe", "hand=human"} <= set(
        got.stdout.split()), got.stdout
