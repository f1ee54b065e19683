"""The task catalogue: every task composes, validates and expands; motion segments behave."""
from __future__ import annotations

import numpy as np
import pytest
from omegaconf import OmegaConf

from pipeline.app import compose_config
from pipeline.regress import catalogue
from pipeline.runner import prepare
from stages.lib.geometry import so3
from stages.lib.tasks.model import ObjectModel
from stages.lib.tasks.motion import expand
from tests.conftest import run_pipeline_cli

TASKS = catalogue()


def task_of(name: str, *overrides: str) -> dict:
    cfg = compose_config([f"task={name}", *overrides])
    prepare(cfg)  # the whole validation, geometry included
    return OmegaConf.to_container(cfg, resolve=True)


def test_catalogue_is_complete():
    expected = {"translate", "vertical_rotate", "rotate_180", "rotate_bow_out", "pickup_rotate",
                "vertical_flip", "draw_triangle", "draw_box", "tabletop_rotate_side",
                "tabletop_rotate_top", "horizontal", "horizontal_gravity", "circle",
                "circle_gravity", "hemisphere", "sphere_rotate", "sphere_rotate_translate",
                "sphere_rotate_xy_translate", "pencil_pickup", "sphere_translate",
                "egg_rotate", "ball_rotate", "ball_translate",
                # Wimböck et al.'s experiments on the DLR Hand II
                "impedance_rotation_step", "impedance_translation_step",
                # kinds the papers lack, written as a user would
                "box_push", "box_tip_edge", "capsule_flip", "cylinder_flip", "cone_lift_turn",
                "pebble_shift_turn", "heavy_box_translate", "light_sphere_rotate",
                "cylinder_twist_side", "box_lift_from_above"}
    assert set(TASKS) == expected


@pytest.mark.parametrize("name", TASKS)
def test_every_task_composes_and_expands(name):
    c = task_of(name)
    assert c["task"]["name"] == name
    path = expand(c["task"])
    model = ObjectModel.from_config(c["object"])
    assert model.mass > 0 and np.all(np.linalg.eigvalsh(model.inertia) > 0)
    assert path.goal_mask[-1] and np.all(np.isfinite(path.pos))
    assert np.allclose(np.linalg.norm(path.quat, axis=1), 1.0)
    # the chain is continuous: no frame-to-frame jump beyond what the peak speed allows
    dt = path.dt
    step = np.linalg.norm(np.diff(path.pos, axis=0), axis=1)
    turn = so3.quatdist(path.quat[:-1], path.quat[1:])
    assert step.max() <= 1.05 * np.linalg.norm(path.velocity(), axis=1).max() * dt + 1e-12
    assert turn.max() <= 1.05 * np.linalg.norm(path.angular_velocity(), axis=1).max() * dt + 1e-9
    # the initial contacts lie on the surface (chosen ones: tests/test_contacts.py)
    if c["task"]["contacts"] == "auto":
        assert 2 <= c["task"]["n_contacts"] <= 8
        return
    d = model.shape.signed_distance(np.asarray(c["task"]["contacts"], dtype=float))
    assert np.abs(d).max() <= 1e-3


def test_cfg_job_prints_the_composed_task(catalogue_outputs):
    # the CLI runs the real DAG (under profile=ci, from the catalogue's cache where it has it)
    res = run_pipeline_cli(catalogue_outputs, "task=egg_rotate", "profile=ci", fixture=False)
    assert res.returncode == 0, res.stderr
    import subprocess
    import sys

    from tests.conftest import REPO

    out = subprocess.run([sys.executable, "-m", "pipeline", "--cfg", "job", "task=egg_rotate"],
                         cwd=REPO, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    cfg = OmegaConf.create(out.stdout)
    assert cfg.task.name == "egg_rotate" and cfg.object.shape == "egg"


def test_a_90_degree_rotation_ends_at_the_expected_quaternion():
    c = task_of("vertical_rotate")
    path = expand(c["task"])
    want = so3.from_axis_angle(np.array([0.0, 0.0, 1.0]), np.pi / 2)
    assert so3.quatdist(path.quat[-1], want) < 1e-12
    assert np.allclose(path.pos[-1], path.pos[0])


def test_rotation_about_an_offset_axis_moves_the_centre_on_a_circle():
    c = task_of("rotate_bow_out")
    path = expand(c["task"])
    pivot = np.array([0.0, 0.05, 0.12])
    r = np.linalg.norm(path.pos - pivot, axis=1)
    assert np.allclose(r, 0.05)
    assert np.allclose(path.pos[-1], [0.0, 0.05, 0.17], atol=1e-12)


def test_a_circle_returns_to_its_start():
    c = task_of("circle")
    path = expand(c["task"])
    assert np.allclose(path.pos[-1], path.pos[0], atol=1e-12)
    centre = path.pos[0] - np.array([0.03, 0.0, 0.0])
    assert np.allclose(np.linalg.norm(path.pos - centre, axis=1), 0.03)
    assert path.goal_mask[1:].all()  # the task commands every frame, the hold's too
    free = dict(c["task"])
    free["motion"] = [dict(seg, track=False) for seg in c["task"]["motion"]]
    loose = expand(free)
    T = len(loose.t)
    ends = [k for k in range(1, T) if k == T - 1 or loose.segment[k + 1] != loose.segment[k]]
    # track: false leaves the way to the plan: only each segment's end is a goal
    assert np.flatnonzero(loose.goal_mask).tolist() == ends


def test_hemisphere_sweep_stays_on_the_hemisphere_and_returns_to_the_pole():
    c = task_of("hemisphere")
    path = expand(c["task"])
    centre = path.pos[0] - np.array([0.0, 0.0, 0.03])
    assert np.allclose(np.linalg.norm(path.pos - centre, axis=1), 0.03)
    assert np.all(path.pos[:, 2] >= centre[2] - 1e-12)
    assert np.allclose(path.pos[-1], path.pos[0], atol=1e-12)
    lowest = np.degrees(np.arcsin((path.pos[:, 2] - centre[2]).min() / 0.03))
    assert lowest == pytest.approx(30.0, abs=0.5)


def test_drawing_path_moves_the_pen_tip_through_the_waypoints():
    c = task_of("draw_triangle")
    path = expand(c["task"])
    tip = path.pos + so3.rotate(path.quat, path.ce_point_local)
    assert np.allclose(tip, path.ce_target)
    assert np.allclose(tip[:, 2], 0.0, atol=1e-12)  # on the table
    for wp in c["task"]["motion"][0]["points"]:
        assert np.min(np.linalg.norm(tip - np.asarray(wp), axis=1)) < 2e-3
    assert np.allclose(tip[-1], tip[0], atol=1e-12)


def test_chain_segments_meet_and_time_step_scales():
    c = task_of("sphere_rotate_xy_translate")
    path = expand(c["task"])
    assert np.allclose(path.pos[-1] - path.pos[0], [0.03, 0.03, 0.0])
    boundaries = np.nonzero(np.diff(path.segment))[0]
    for k in boundaries[1:]:  # smooth profiles: at rest where two segments meet
        assert np.linalg.norm(path.pos[k + 1] - path.pos[k]) < 1e-4
    coarse = expand(c["task"], dt_scale=2.0)
    assert coarse.dt == pytest.approx(2 * path.dt)
    assert np.allclose(coarse.pos[-1], path.pos[-1])


def test_egg_task_places_the_egg_origin_as_in_002():
    c = task_of("egg_rotate")
    path = expand(c["task"])
    model = ObjectModel.from_config(c["object"])
    origin = path.pos + so3.rotate(path.quat, model.shape.offset)
    # C_o stays on the rotation axis through (0, 0, -0.150) m
    assert np.allclose(origin, [0.0, 0.0, -0.150], atol=1e-6)
    tilt = np.degrees(so3.quatdist(path.quat[-1], so3.identity()))
    assert tilt == pytest.approx(45.0)
