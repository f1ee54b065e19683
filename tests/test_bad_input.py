"""Malformed configs stop before any computation: one line naming the key, exit 2, nothing
written."""
from __future__ import annotations

import pytest

from tests.conftest import run_pipeline_cli

CASES = [
    (["task=nope"], "task"),
    (["object.mass=abc"], "object.mass"),
    (["object.mass=-1.0"], "object.mass"),
    (["task.mu=0.0"], "task.mu"),
    (["task.start.rpy_deg=null", "task.start.quat=[0,0,0,0]"], "task.start.quat"),
    (["object=mesh_sphere", "object.mesh=no_such_mesh.ply"], "object.mesh"),
    (["task.contacts=[[0.1,0,0]]"], "task.contacts[0]"),
    (["task.dt=nan"], "task.dt"),
    (["task.motion=[{type: spin, duration: 1.0}]"], "task.motion[0].type"),
    (["task=sphere_rotate", "object.radius=-0.01"], "object.radius"),
    (["task.motion=[{type: rotate, axis: [0,0,0], angle_deg: 90.0}]"], "task.motion[0].axis"),
    (["until=nowhere"], "until"),
    (["force=[nothing]"], "force[0]"),
    (["pipeline.stages.motion._target_=os.system"], "pipeline.stages.motion._target_"),
    (["task.mu=inf"], "task.mu"),
    (["task.motion=[{type: translate, duration: 1.0}]"], "task.motion[0].delta"),
    (["hand=karlsruhe", "hand.fingers.0.axes=[[0,0,0],[0,1,0],[0,1,0]]"], "hand"),
    (["hand.kind=robotic"], "hand.kind"),
    (["stage.synthesis.on_short=maybe"], "stage.synthesis.on_short"),
    (["stage.grasp_quality.cone=round"], "stage.grasp_quality.cone"),
]


@pytest.mark.parametrize("overrides,key", CASES, ids=[c[1] + ":" + c[0][-1] for c in CASES])
def test_bad_input_exits_2_with_one_line(tmp_path, overrides, key):
    outputs = tmp_path / "outputs"
    res = run_pipeline_cli(outputs, *overrides, fixture=False)
    assert res.returncode == 2, (res.stdout, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith(f"config error: {key}"), lines[0]
    assert "Traceback" not in res.stderr and res.stdout == ""
    assert not outputs.exists()  # no cache, no run directory
