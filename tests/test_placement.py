"""The palm's default placement (``task.base: auto``, stages/lib/grasp_analysis/placement.py) and the
contacts stage's refusal of a grasp that cannot hold the object: a user's task, a cone mesh
lifted and turned with ``contacts: auto``, runs from the side where the palm below would
leave only the flat base; with the palm below given, the grasp is refused in one sentence."""
from __future__ import annotations

import json

import numpy as np
import pytest

from stages.lib.grasp_analysis import placement


def test_every_candidate_palm_faces_the_object_from_its_distance_and_none_below_a_table():
    task = {"start": {"pos": [0.1, -0.2, 0.3]}}
    sides = placement.candidates(task)
    assert [s for s, _ in sides] == [s for s, _ in placement.SIDES]
    for _, base in sides:
        n = placement.palm_normal(base["rpy_deg"])
        assert np.linalg.norm(n) == pytest.approx(1.0)
        np.testing.assert_allclose(np.asarray(base["pos"]) + placement.DISTANCE * n,
                                   task["start"]["pos"], atol=1e-9)
    # the catalogue's convention: below, at the origin for an object 0.12 m up
    below = placement.candidates({"start": {"pos": [0.0, 0.0, 0.12]}})[0]
    assert below == ("below", {"pos": [0.0, 0.0, 0.0], "rpy_deg": [0.0, 0.0, 0.0],
                               "radius": placement.RADIUS})
    on_table = placement.candidates({"start": {"pos": [0.0, 0.0, 0.03]},
                                     "table": {"height": 0.0, "mu": 0.5}})
    assert "below" not in [s for s, _ in on_table] and len(on_table) == 4


def test_given_contacts_face_the_palm():
    up = {"start": {"pos": [0.0, 0.0, 0.12]}}
    # translate's pinch from the sides and the bottom: the palm below
    assert placement.facing(up, np.array([[0, 1.0, 0], [0, -1.0, 0], [0, 0, -1.0]]))[0] == \
        "below"
    # tabletop_rotate_side's contacts on +x, -x and -y: the palm on the -y side
    table = {"start": {"pos": [0.0, 0.0, 0.03]}, "table": {"height": 0.0, "mu": 0.4}}
    assert placement.facing(table, np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, -1.0, 0]]))[0] == \
        "-y"
    # normals that cancel out: the first side allowed
    assert placement.facing(table, np.array([[1.0, 0, 0], [-1.0, 0, 0]]))[0] == "-y"


def test_the_first_side_with_force_closure_is_kept_else_the_largest_epsilon():
    assert placement.first_closing([("below", {}, 0.0, None), ("-y", {}, 0.1, None),
                                    ("+y", {}, 0.3, None)]) == 1
    assert placement.first_closing([("below", {}, 0.0, None), ("-y", {}, 0.0, None)]) == 0


@pytest.fixture(scope="module")
def cone_runs(tmp_path_factory):
    """A user's own task as README's section on tasks describes: a cone (open3d, PLY, metres)
    lifted 30 mm and turned 60 degrees with gravity, contacts: auto, no base given; the same
    with the palm below given; and a box pinched on its top face and one side."""
    import open3d as o3d

    from tests.conftest import cli_batch

    root = tmp_path_factory.mktemp("placement")
    conf = root / "mine"
    (conf / "task").mkdir(parents=True)
    (conf / "object").mkdir()
    mesh = o3d.geometry.TriangleMesh.create_cone(radius=0.03, height=0.08, resolution=40,
                                                 split=2)
    o3d.io.write_triangle_mesh(str(conf / "object" / "cone.ply"), mesh)
    (conf / "object" / "cone.yaml").write_text(
        f"name: cone\nshape: mesh\nmesh: {conf / 'object' / 'cone.ply'}\ndensity: 600.0\n")
    (conf / "task" / "cone_lift_turn.yaml").write_text("""# @package _global_
defaults:
  - override /object: cone
task:
  name: cone_lift_turn
  start: {pos: [0.0, 0.0, 0.12], rpy_deg: [0.0, 0.0, 0.0]}
  motion:
    - {type: translate, delta: [0.0, 0.0, 0.03], duration: 1.0}
    - {type: rotate, axis: [1.0, 0.0, 0.0], angle_deg: 60.0, duration: 2.0}
    - {type: hold, duration: 0.25}
  contacts: auto
  n_contacts: 3
""")
    common = ["profile=ci", f"hydra.searchpath=[file://{conf}]"]
    cases = {
        "auto": [*common, "task=cone_lift_turn", "until=floating",
                 f"paths.outputs={root / 'auto'}"],
        "below": [*common, "task=cone_lift_turn", "until=floating",
                  f"paths.outputs={root / 'below'}",
                  "task.base={pos: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 0.0], radius: 0.05}"],
        "given": ["profile=ci", "task=translate", "until=floating",
                  f"paths.outputs={root / 'given'}",
                  "task.contacts=[[0.02,0.0,0.03],[-0.02,0.0,0.03],[0.03,0.0,0.0]]"],
        "weightless": ["profile=ci", "task=translate", "until=contacts", "task.gravity=false",
                       f"paths.outputs={root / 'weightless'}",
                       "task.contacts=[[0.02,0.0,0.03],[-0.02,0.0,0.03],[0.03,0.0,0.0]]"],
    }
    out = cli_batch(list(cases.values()), root / "batch", timeout=900)
    return dict(zip(cases, out)), root


def test_the_palm_goes_where_a_grasp_holds_and_the_plan_follows(cone_runs):
    from pipeline import api

    results, root = cone_runs
    res = results["auto"]
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    (run_dir,) = (root / "auto" / "runs").iterdir()
    run = api.load(run_dir)
    c = run.stages["contacts"]
    assert c.metrics["base_source"] == "chosen" and c.metrics["base_side"] != "below"
    assert c.metrics["force_closure"] and c.metrics["epsilon"] > 0.05
    placed = json.loads((run_dir / "contacts" / "base.json").read_text())
    assert (placed["side"], placed["base"]) in placement.candidates(
        {"start": {"pos": [0.0, 0.0, 0.12]}})
    assert run.stages["floating"].metrics["valid"]


def test_a_grasp_without_force_closure_is_refused_naming_what_to_widen(cone_runs):
    results, _ = cone_runs
    below, given = results["below"], results["given"]
    for res in (below, given):
        assert res.returncode == 1, res.stdout[-2000:]
        assert "contacts        failed" in res.stdout and "floating        skipped" in res.stdout
    assert "no force closure (epsilon 0)" in below.stdout
    assert "(task.base)" in below.stdout and "stage.contacts.approach_deg" in below.stdout
    assert "(task.contacts)" in given.stdout and "task.contacts: auto" in given.stdout
    # without gravity nothing pulls the object out of the hand: the grasp may go on
    assert results["weightless"].returncode == 0, results["weightless"].stdout[-2000:]
