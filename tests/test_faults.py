"""Faults of the file system become one line naming the path and the problem (exit 1), with
the run's record written where it can be and printed where it cannot; a killed run is
visibly incomplete."""
from __future__ import annotations

import json
import os
import subprocess
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import pytest

from tests.conftest import env_with, run_pipeline_cli, started


@contextmanager
def tmpfs(path: Path, size: str, readonly: bool = False) -> Iterator[Path]:
    """A small file system of its own (needs root and mount rights; skips otherwise)."""
    path.mkdir(parents=True, exist_ok=True)
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                         capture_output=True, text=True)
    if res.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {res.stderr.strip()}")
    try:
        if readonly:
            subprocess.run(["mount", "-o", "remount,ro", str(path)], check=True)
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], check=False)


def _one_line(res: subprocess.CompletedProcess) -> str:
    assert res.returncode == 1, (res.stdout, res.stderr)
    assert "Traceback" not in res.stderr, res.stderr
    return res.stderr.strip().splitlines()[0]


def test_outputs_that_cannot_be_created(tmp_path):
    line = _one_line(run_pipeline_cli(Path("/proc/handdesign-x")))
    assert line == ("output error: /proc/handdesign-x (paths.outputs): does not exist and "
                    "cannot be created")
    afile = tmp_path / "afile"
    afile.write_text("mine\n")
    line = _one_line(run_pipeline_cli(afile))
    assert line == f"output error: {afile} (paths.outputs): exists and is not a directory"
    assert afile.read_text() == "mine\n"


def test_read_only_outputs(tmp_path):
    with tmpfs(tmp_path / "ro", "1m", readonly=True) as ro:
        line = _one_line(run_pipeline_cli(ro / "out"))
        assert line == f"output error: {ro / 'out'} (paths.outputs): read-only file system"


def test_a_full_disk_names_the_file_and_keeps_or_prints_the_record(tmp_path):
    with tmpfs(tmp_path / "full", "512k") as full:
        # leave room for the run directory (its composed config grows with the stage settings)
        # and a stage's arrays, not for its metrics
        st = os.statvfs(full)
        (full / "fill").write_bytes(b"\0" * (st.f_bavail * st.f_frsize - 28 * 1024))
        res = run_pipeline_cli(full / "out")
        assert res.returncode == 1 and "Traceback" not in res.stderr, res.stderr
        failed = next(ln for ln in res.stderr.splitlines() if ln.startswith("failed: a ("))
        assert "no space left on device" in failed and "/metrics.json" in failed
        # the stage's metrics reach the user although they could not be written
        record = next(ln for ln in res.stderr.splitlines() if ln.startswith("a: metrics: "))
        assert json.loads(record.split(": ", 2)[2])["value"] == 1.0
        (run,) = (full / "out" / "runs").iterdir()
        manifest = json.loads((run / "manifest.json").read_text())
        assert manifest["ok"] is False and manifest["stages"]["a"]["state"] == "failed"
        assert not list((full / "out" / "cache").glob("a/*"))  # nothing half cached
        # with room again, the same command computes everything
        (full / "fill").unlink()
        res = run_pipeline_cli(full / "out")
        assert res.returncode == 0, res.stderr


def test_a_killed_run_is_visibly_incomplete(outputs, tmp_path):
    mark = tmp_path / "mark"
    with started(outputs, env_with(FIXTURE_SLEEP="b", FIXTURE_MARK=str(mark)), mark):
        pass  # b is computing: the run is killed here
    (run,) = (outputs / "runs").iterdir()
    manifest = json.loads((run / "manifest.json").read_text())
    assert manifest["complete"] is False and manifest["ok"] is False
    assert list(manifest["stages"]) == ["a"] and manifest["selected"] == ["a", "b", "c"]
    res = run_pipeline_cli(outputs)
    assert res.returncode == 0
    newest = max((outputs / "runs").iterdir(), key=lambda p: p.name)
    done = json.loads((newest / "manifest.json").read_text())
    assert done["complete"] is True and done["ok"] is True


def test_the_run_directory_stays_inside_the_outputs(outputs):
    """Defence in depth behind the task.name check: a run directory is resolved and must be
    inside paths.outputs/runs."""
    from pipeline.errors import ConfigError
    from pipeline.runner import _inside

    root = outputs / "runs"
    assert _inside(root / "a_b", root, "task.name") == (root / "a_b").resolve()
    with pytest.raises(ConfigError, match="task.name: resolves to .* outside"):
        _inside(root / ".." / ".." / "escaped", root, "task.name")
