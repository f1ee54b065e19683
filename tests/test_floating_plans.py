"""Floating plans of the acceptance tasks are physically valid, checked here from the
artifact arrays alone (independently of the stage's own metrics)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pipeline.app import compose_config
from pipeline.runner import prepare, run_pipeline
from stages.lib.geometry.shapes import make_shape
from tests.mcap_check import read_messages, validate_mcap
from tests.physics import assert_plan_physics, floating_executability

pytestmark = pytest.mark.slow

TASKS = ["translate", "vertical_rotate", "rotate_180", "vertical_flip", "pickup_rotate",
         "draw_triangle", "sphere_rotate_translate", "egg_rotate", "ball_rotate",
         "tabletop_rotate_top", "tabletop_rotate_side", "draw_box"]


@pytest.fixture
def outputs(catalogue_outputs) -> Path:
    return catalogue_outputs


def run_task(outputs: Path, task: str, *overrides: str):
    cfg = compose_config([f"task={task}", "profile=ci", f"paths.outputs={outputs}",
                          "until=floating", *overrides])
    result = run_pipeline(cfg, prepare(cfg))
    rec = result.records["floating"]
    assert rec.state in ("computed", "cached"), rec.reason
    return cfg, Path(rec.path)


@pytest.mark.parametrize("task,overrides", [(t, ()) for t in TASKS]
                         + [("sphere_rotate", ("object=mesh_sphere",))],
                         ids=TASKS + ["sphere_rotate-mesh"])
def test_plan_is_valid(outputs, task, overrides):
    cfg, entry = run_task(outputs, task, *overrides)
    meta = json.loads((entry / "meta.json").read_text())
    with np.load(entry / "artifact.npz", allow_pickle=False) as z:
        a = {k: z[k] for k in z.files}
    shape = make_shape(dict(cfg.object))
    assert_plan_physics(a, meta, shape)
    # and executable: the commanded path, exact balance, contacts that move as fingertips
    # could, a table that only resists (DESIGN 11), all from the arrays alone
    e = floating_executability(a, meta, shape)
    assert e["executable"], e
    metrics = json.loads((entry / "metrics.json").read_text())
    assert metrics["valid"] is True and metrics["status"] == "ok"


def test_scene_reads_back_one_message_per_frame(outputs):
    _, entry = run_task(outputs, "vertical_flip")
    msgs = read_messages(entry / "scene.mcap")
    with np.load(entry / "artifact.npz", allow_pickle=False) as z:
        T = len(z["t"])
    scenes = [m for name, _, m in msgs if name == "foxglove.SceneUpdate"]
    assert len(scenes) == T
    assert {m[0] for m in msgs} == {"foxglove.SceneUpdate", "foxglove.FrameTransforms"}
    assert validate_mcap(entry / "scene.mcap").topics == {"/scene": T, "/tf": T}
    ids = {e["id"] for e in scenes[0]["entities"]}
    assert {"object", "contacts"} <= ids
    for png in ("object_path.png", "contact_forces.png", "contact_schedule.png"):
        assert (entry / png).stat().st_size > 1000
