"""The floating stage's recoveries: a plan that falls short is solved again, in the stated
order, and the plan kept says which recovery made it; the plans so rescued are checked from
their arrays alone."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pipeline.app import compose_config
from pipeline.errors import ConfigError
from pipeline.runner import prepare, run_pipeline
from stages.floating.stage import recovery_params
from stages.lib.geometry.shapes import make_shape
from tests.physics import assert_plan_physics, floating_executability

#: a sphere rolled over by 150 degrees under gravity, written as a user would: its default
#: plan lets the contacts race over the surface (about 45 mm/s, turning back and forth)
ROLL_OVER = """# @package _global_
defaults:
  - override /object: sphere
task:
  name: roll_over
  description: roll a sphere over 150 degrees about x with gravity
  start: {pos: [0.0, 0.0, 0.12], rpy_deg: [0.0, 0.0, 0.0]}
  motion:
    - {type: rotate, axis: [1.0, 0.0, 0.0], angle_deg: 150.0, duration: 2.0}
    - {type: hold, duration: 0.25}
  contacts:
    - [0.0, 0.034641, -0.02]
    - [-0.03, -0.0173205, -0.02]
    - [0.03, -0.0173205, -0.02]
"""

#: a continuation that jumps to full physics with noise that scrambles the contact
#: activities: its plan leaves frames that no force in the cones can balance
ROUGH = "stage.floating.schedule=[{physics:0.01,iterations:30,noise:0},{physics:1.0,iterations:60,noise:0.3}]"


@pytest.fixture(scope="module")
def user_conf(tmp_path_factory) -> Path:
    conf = tmp_path_factory.mktemp("conf")
    (conf / "task").mkdir()
    (conf / "task" / "roll_over.yaml").write_text(ROLL_OVER)
    return conf


def floating(outputs: Path, *overrides: str):
    cfg = compose_config(["profile=ci", f"paths.outputs={outputs}", "until=floating",
                          *overrides])
    result = run_pipeline(cfg, prepare(cfg))
    return cfg, result.records["floating"]


def load(entry: Path) -> tuple[dict, dict, dict]:
    with np.load(entry / "artifact.npz", allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    return (arrays, json.loads((entry / "meta.json").read_text()),
            json.loads((entry / "metrics.json").read_text()))


def assert_executable(cfg, entry: Path) -> dict:
    a, meta, metrics = load(entry)
    shape = make_shape(dict(cfg.object))
    assert_plan_physics(a, meta, shape)
    e = floating_executability(a, meta, shape)
    assert e["executable"], e
    return metrics


@pytest.mark.slow
def test_an_unbalanced_plan_is_recovered(tmp_path):
    """The first attempt leaves frames that cannot be balanced; the first recovery (physics
    raised in five steps, from the initial guess again) gives a plan that holds."""
    cfg, rec = floating(tmp_path, "task=sphere_rotate", ROUGH)
    assert rec.state == "computed", rec.reason
    metrics = assert_executable(cfg, Path(rec.path))
    assert metrics["recovery"] == "gentle_continuation"
    assert metrics["recoveries_tried"] == 1
    meta = json.loads((Path(rec.path) / "meta.json").read_text())
    assert "frames that cannot be balanced" in meta["first_attempt"]
    assert meta["recoveries"] == [{"name": "gentle_continuation", "valid": True,
                                   "shortfall": ""}]


@pytest.mark.slow
def test_without_recoveries_the_same_start_fails(tmp_path):
    _, rec = floating(tmp_path, "task=sphere_rotate", ROUGH, "stage.floating.recoveries=[]")
    assert rec.state == "failed"
    assert "frames that cannot be balanced" in rec.reason
    assert "recoveries tried" not in rec.reason


@pytest.mark.slow
def test_a_user_task_at_the_defaults_is_recovered(tmp_path, user_conf):
    cfg, rec = floating(tmp_path, f"hydra.searchpath=[file://{user_conf}]", "task=roll_over")
    assert rec.state == "computed", rec.reason
    metrics = assert_executable(cfg, Path(rec.path))
    assert metrics["recovery"] != "none"
    meta = json.loads((Path(rec.path) / "meta.json").read_text())
    assert "contact speed" in meta["first_attempt"]


@pytest.mark.slow
def test_when_every_recovery_falls_short_the_stage_fails_naming_them(tmp_path, user_conf):
    _, rec = floating(tmp_path, f"hydra.searchpath=[file://{user_conf}]", "task=roll_over",
                      "stage.floating.recoveries=[{name:same_again}]")
    # the one recovery repeats the first attempt (same schedule, weights and seed), so it
    # falls short the same way
    assert rec.state == "failed"
    assert "contact speed" in rec.reason
    assert rec.reason.endswith("(recoveries tried, each short too: same_again)")


@pytest.mark.slow
def test_a_valid_first_attempt_tries_no_recovery(tmp_path):
    cfg, rec = floating(tmp_path, "task=sphere_rotate")
    metrics = assert_executable(cfg, Path(rec.path))
    assert metrics["recovery"] == "none" and metrics["recoveries_tried"] == 0


def test_recovery_params_scale_weights_and_replace_the_schedule():
    params = {"weights": {"contactVelocity": 2.0, "task": 5.0},
              "schedule": [{"physics": 1.0, "iterations": 3, "noise": 0.0}], "alpha": 1.0}
    out = recovery_params(params, {"name": "x", "weight_factors": {"contactVelocity": 10.0},
                                   "schedule": None})
    assert out["weights"] == {"contactVelocity": 20.0, "task": 5.0}
    assert out["schedule"] is params["schedule"] and out["alpha"] == 1.0
    sched = [{"physics": 0.5, "iterations": 7, "noise": 0.0}]
    assert recovery_params(params, {"name": "y", "schedule": sched})["schedule"] is sched
    assert params["weights"]["contactVelocity"] == 2.0  # the stage's own are left alone


@pytest.mark.parametrize("override,key", [
    ("stage.floating.recoveries=[{name:a,weight_factors:{contactSpeed:2.0}}]",
     "stage.floating.recoveries[0].weight_factors.contactSpeed"),
    ("stage.floating.recoveries=[{name:a,seed_offset:-1}]", "seed_offset"),
    ("stage.floating.recoveries=[{seed_offset:1}]", "name"),
])
def test_a_bad_recovery_is_refused_naming_the_key(tmp_path, override, key):
    from pipeline.runner import prepare as prep

    with pytest.raises(ConfigError) as err:
        cfg = compose_config(["task=sphere_rotate", "profile=ci",
                              f"paths.outputs={tmp_path}", override])
        prep(cfg)
    assert key in str(err.value)
    assert not any(tmp_path.iterdir())
