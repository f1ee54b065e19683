"""Floating plans of the acceptance tasks are physically valid, checked here from the
artifact arrays alone (independently of the stage's own metrics)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pipeline.app import compose_config
from pipeline.runner import prepare, run_pipeline
from stages.geometry import so3
from stages.geometry.shapes import make_shape
from stages.viz.scene import read_messages

pytestmark = pytest.mark.slow

TASKS = ["translate", "vertical_rotate", "rotate_180", "vertical_flip", "pickup_rotate",
         "draw_triangle", "sphere_rotate_translate", "egg_rotate", "ball_rotate"]


@pytest.fixture(scope="module")
def outputs(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("floating")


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
    m, I, g = meta["mass"], np.asarray(meta["inertia"]), np.asarray(meta["gravity"])
    t, p, q = a["t"], a["object_pos"], a["object_quat"]
    dt = t[1] - t[0]
    c, f, r = a["contact_c"], a["contact_force_world"], a["contact_pos_local"]
    env = a["contact_is_environment"]
    assert set(np.unique(c)) <= {0.0, 1.0}  # snapped
    # Newton-Euler with the object at rest before and after the plan
    pad = np.vstack([p[:1], p, p[-1:]])
    acc = (pad[2:] - 2 * pad[1:-1] + pad[:-2]) / dt**2
    applied = c[..., None] * f
    lin = applied.sum(axis=1) + m * g - m * acc
    qpad = np.vstack([q[:1], q, q[-1:]])
    phi = so3.log(so3.mul(so3.conj(qpad[:-1]), qpad[1:]))  # body rotation of each step
    w_body = (phi[1:] + phi[:-1]) / (2 * dt)
    wd_body = (phi[1:] - phi[:-1]) / dt**2
    Ldot = wd_body @ I.T + np.cross(w_body, w_body @ I.T)
    arm = so3.rotate(q[:, None, :], r)
    ang = np.cross(arm, applied).sum(axis=1) - so3.rotate(q, Ldot)
    gn = np.linalg.norm(g)
    fb = 0.01 * m * gn if gn > 0 else 1e-3
    assert np.linalg.norm(lin, axis=1).max() <= fb
    assert np.linalg.norm(ang, axis=1).max() <= fb * shape.bounding_radius()
    # active contacts on the surface, inside their friction cones; inactive ones carry nothing
    active = c > 0.5
    sd = shape.signed_distance(r)
    assert np.abs(sd[active]).max() <= 1e-3
    n_world = so3.rotate(q[:, None, :], shape.project(r)[1])
    axis = np.where(env[None, :, None], np.array([0.0, 0.0, 1.0]), -n_world)
    mu = np.asarray(meta["contact_mu"])[None, :]
    fn = np.einsum("tja,tja->tj", f, axis)
    ft = np.linalg.norm(f - fn[..., None] * axis, axis=-1)
    assert np.all(fn[active] >= -1e-9)
    assert np.all(ft[active] <= mu.repeat(len(t), 0)[active] * fn[active] + 1e-6)
    assert np.linalg.norm(applied, axis=-1)[~active].max(initial=0.0) <= 1e-3
    if env.any():  # table contacts on the table
        h = meta["table_height"]
        wz = p[:, None, 2] + arm[..., 2]
        assert np.abs(wz - h)[active & env[None, :]].max(initial=0.0) <= 1e-3
    # the goal is reached
    assert np.linalg.norm(p[-1] - a["goal_pos"][-1]) <= 2e-3
    assert np.degrees(so3.quatdist(q[-1], a["goal_quat"][-1])) <= 2.0
    metrics = json.loads((entry / "metrics.json").read_text())
    assert metrics["valid"] is True and metrics["status"] == "ok"


def test_scene_reads_back_one_message_per_frame(outputs):
    _, entry = run_task(outputs, "vertical_flip")
    msgs = read_messages(entry / "scene.mcap")
    with np.load(entry / "artifact.npz", allow_pickle=False) as z:
        T = len(z["t"])
    assert len(msgs) == T
    assert {m[0] for m in msgs} == {"foxglove.SceneUpdate"}
    ids = {e["id"] for e in msgs[0][2]["entities"]}
    assert {"object", "contacts"} <= ids
    for png in ("object_path.png", "contact_forces.png", "contact_schedule.png"):
        assert (entry / png).stat().st_size > 1000
