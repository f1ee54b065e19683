"""Automatic initial contacts (stages.lib.grasp_analysis.choice) and the contacts stage: the limits a
contact must meet, the search's objective, and the pipeline from chosen contacts."""
from __future__ import annotations

import json

import numpy as np
import pytest

from stages.lib.geometry import so3
from stages.lib.geometry.shapes import make_shape
from stages.lib.grasp_analysis.choice import Grasp, Limits, antipodality, choose, surface_samples
from stages.lib.grasp_analysis.wrench import exact_epsilon, wrench_maps

BOX = {"shape": "box", "half_extents": [0.03, 0.03, 0.03]}
SPHERE = {"shape": "sphere", "radius": 0.04}


def grasp(obj=BOX, pos=(0.0, 0.0, 0.12), quat=(0.0, 0.0, 0.0, 1.0), table=None, env=None,
          path=None, mu=0.8):
    """The object above a palm at the origin facing up (+z)."""
    pos = np.asarray(pos, float)
    return Grasp(make_shape(obj), pos, np.asarray(quat, float), mu, np.zeros(3),
                 np.array([0.0, 0.0, 1.0]),
                 np.zeros((0, 3)) if env is None else np.asarray(env, float), 0.5, table, 8,
                 *(path if path is not None else (None, None)))


def test_surface_samples_lie_on_the_surface_with_outward_normals():
    for obj in (BOX, SPHERE, {"shape": "capsule", "radius": 0.004, "half_height": 0.07}):
        shape = make_shape(obj)
        x, n = surface_samples(shape, 300)
        assert len(x) > 150
        assert np.abs(shape.signed_distance(x)).max() < 1e-9
        np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0)
        # outward: a step out along the normal leaves the object
        assert (shape.signed_distance(x + 1e-4 * n) > 0).all()


def test_reach_is_the_palms_half_space_along_the_path():
    g = grasp(obj=SPHERE)
    lim = Limits(approach_deg=90.0, tip_radius=0.008, edge_margin=0.0)
    x, n = surface_samples(g.shape, 400)
    ok = lim.allowed(g, x, n)
    # the palm is below: the lower hemisphere (and the equator) only
    np.testing.assert_array_equal(ok, n[:, 2] <= 1e-9)
    # a narrower cone
    ok60 = Limits(approach_deg=60.0, edge_margin=0.0).allowed(g, x, n)
    np.testing.assert_array_equal(ok60, -n[:, 2] >= np.cos(np.radians(60.0)) - 1e-9)
    # a flip about x carries every normal but +-x through the upper half
    angles = np.radians(np.linspace(0.0, 180.0, 19))[1:]
    path = (np.tile(g.pos, (len(angles), 1)),
            so3.exp(angles[:, None] * np.array([1.0, 0.0, 0.0])))
    gb = grasp(path=path)
    pts = np.array([[0.03, 0.01, 0.0], [-0.03, 0.0, 0.01], [0.0, 0.0, -0.03], [0.0, -0.03, 0.0],
                    [0.0, 0.03, 0.0]])
    _, nb, _ = gb.shape.project(pts)
    # +x, -x stay horizontal; the bottom turns up; -y turns through the bottom and back up
    # at 180 deg it is +y... (0, -cos, -sin): below the centre all the way; +y passes the top
    np.testing.assert_array_equal(Limits(edge_margin=0.0).allowed(gb, pts, nb),
                                  [True, True, False, True, False])
    rep = Limits(edge_margin=0.0).report(gb, pts[:2], nb[:2])
    assert rep["approach_angle_max_deg"] == pytest.approx(90.0)


def test_table_clearance_and_edge_margin():
    # a box resting on a table at z = 0, the palm above it
    g = Grasp(make_shape(BOX), np.array([0.0, 0.0, 0.03]), so3.identity(), 0.8,
              np.array([0.0, 0.0, 0.2]), np.array([0.0, 0.0, -1.0]), table_height=0.0)
    lim = Limits(approach_deg=90.0, tip_radius=0.008, table_clearance=0.002, edge_margin=0.008)
    pts = np.array([[0.03, 0.0, 0.0],      # side face, middle: tip 30 mm above the table
                    [0.03, 0.0, -0.025],   # side face 5 mm above the table: tip touches it
                    [0.0, 0.0, 0.03],      # top face centre
                    [0.0, 0.027, 0.03],    # top face, 3 mm from an edge
                    [0.03, 0.025, 0.0]])   # side face, 5 mm from a vertical edge
    n = g.shape.project(pts)[1]
    np.testing.assert_array_equal(lim.allowed(g, pts, n), [True, False, True, False, False])
    assert lim.allowed(g, np.array([[0.03, 0.0, -0.02]]), n[:1])[0]  # 10 mm up: clear
    assert lim.report(g, pts[:1], n[:1])["table_clearance_min"] == pytest.approx(0.022)
    # a thin object keeps a margin of half its inner radius
    thin = make_shape({"shape": "capsule", "radius": 0.004, "half_height": 0.07})
    assert Limits(edge_margin=0.008).margin(thin) == pytest.approx(0.002)
    assert Limits(edge_margin=0.008).margin(make_shape(BOX)) == pytest.approx(0.008)


def test_separation_and_antipodality():
    lim = Limits(tip_radius=0.008)
    p = np.array([[0.0, 0.0, 0.0], [0.015, 0.0, 0.0], [0.017, 0.0, 0.0]])
    np.testing.assert_array_equal(lim.separated(p, np.zeros((1, 3))), [False, False, True])
    opposite = np.array([[0.03, 0.0, 0.0], [-0.03, 0.0, 0.0]])
    assert antipodality(opposite, -opposite / 0.03) == pytest.approx(1.0)
    assert antipodality(opposite, np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])) \
        == pytest.approx(0.0)


def test_the_score_is_the_pyramid_epsilon_or_below_every_closed_grasp():
    g = grasp()
    pts = np.array([[0.03, 0.0, 0.0], [-0.03, 0.0, 0.0], [0.0, 0.0, -0.03]])
    n = g.shape.project(pts)[1]
    pw, nw = g.world(pts, n)
    s = g.score(pw, nw)
    assert s == pytest.approx(g.pyramid_epsilon(pw, nw)) and s > 0
    # the exact cones' epsilon is at least the inscribed pyramid's
    assert g.exact_epsilon(pw, nw) >= s
    # independent: the exact epsilon of the same wrench maps, torques over the largest radius
    G = wrench_maps(pw, g.pos, float(np.sqrt(3) * 0.03))
    assert g.exact_epsilon(pw, nw) == pytest.approx(
        exact_epsilon(G, -nw, np.full(3, 0.8)).epsilon, rel=1e-6)
    # two contacts: no closure, a score in (-1, 0) that grows as the pair opposes
    two = g.score(pw[:2], nw[:2])
    skew = g.score(np.array([pw[0], pw[2]]), np.array([nw[0], nw[2]]))
    assert -1.0 < skew < two < 0.0


@pytest.fixture(scope="module")
def box_choice():
    g = grasp()
    lim = Limits(approach_deg=90.0, tip_radius=0.008, edge_margin=0.008)
    return g, lim, choose(g, lim, 3, samples=200, starts=3, rounds=3, candidates=16, seed=4)


def test_the_chosen_contacts_keep_every_limit_and_beat_a_random_start(box_choice):
    g, lim, ch = box_choice
    assert ch.points.shape == (3, 3)
    assert lim.allowed(g, ch.points, ch.normals).all()
    d = np.linalg.norm(ch.points[:, None] - ch.points[None], axis=2)[np.triu_indices(3, 1)]
    assert (d > 2 * lim.tip_radius).all()
    assert np.abs(g.shape.signed_distance(ch.points)).max() < 1e-9
    pw, nw = g.world(ch.points, ch.normals)
    assert ch.epsilon == pytest.approx(g.exact_epsilon(pw, nw), rel=1e-6)
    # the catalogue's box grasp (two side faces and the bottom) is worse
    hand = np.array([[0.03, 0.0, 0.0], [-0.03, 0.0, 0.0], [0.0, 0.0, -0.03]])
    assert ch.epsilon > g.exact_epsilon(*g.world(hand, g.shape.project(hand)[1]))
    # every random feasible start is worse than the choice
    rng = np.random.default_rng(0)
    x, n = ch.samples, g.shape.project(ch.samples)[1]
    pool = np.flatnonzero(ch.sample_allowed)
    for _ in range(5):
        idx = rng.choice(pool, 3, replace=False)
        if lim.separated(x[idx[:1]], x[idx[1:]])[0]:
            assert g.exact_epsilon(*g.world(x[idx], n[idx])) <= ch.epsilon + 1e-9


def test_the_choice_is_seeded(box_choice):
    g, lim, ch = box_choice
    again = choose(g, lim, 3, samples=200, starts=3, rounds=3, candidates=16, seed=4)
    np.testing.assert_array_equal(again.points, ch.points)
    assert again.evaluations == ch.evaluations


def test_no_feasible_contacts_is_a_clear_error():
    g = grasp(obj=SPHERE)
    with pytest.raises(ValueError, match="surface samples stay reachable"):
        choose(g, Limits(approach_deg=1.0), 3, samples=100, starts=1, rounds=1,
               candidates=4, seed=0)
    with pytest.raises(ValueError, match="two fingertip radii"):
        choose(g, Limits(approach_deg=40.0, tip_radius=0.05), 3, samples=100, starts=1,
               rounds=1, candidates=4, seed=0)


#: catalogue tasks whose plan from automatic contacts is tested end to end (with their number
#: of hand contacts); benchmarks/contacts.py runs the whole catalogue
AUTO_TASKS = {"ball_rotate": 4, "circle_gravity": 3, "draw_triangle": 3}


@pytest.fixture(scope="module")
def auto_runs(tmp_path_factory, catalogue_outputs):
    """The three tasks from automatic contacts up to the whole-hand plan, under profile=ci,
    through the command line (two interpreters at once)."""
    from tests.conftest import cli_batch

    root = tmp_path_factory.mktemp("auto-contacts")
    cases = [[f"task={t}", "profile=ci", "task.contacts=auto", f"task.n_contacts={n}",
              "until=whole_hand", f"paths.outputs={root / t}",
              f"cache.dir={catalogue_outputs / 'cache'}"] for t, n in AUTO_TASKS.items()]
    return dict(zip(AUTO_TASKS, cli_batch(cases, root / "batch", timeout=900))), root


@pytest.mark.parametrize("task", list(AUTO_TASKS))
def test_automatic_contacts_give_a_valid_whole_hand_plan(auto_runs, task):
    from pipeline import api
    from stages.lib.grasp_analysis.choice import Grasp, Limits
    from stages.lib.tasks.model import ObjectModel

    results, root = auto_runs
    res = results[task]
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    (run_dir,) = (root / task / "runs").iterdir()
    run = api.load(run_dir)
    c, wh = run.stages["contacts"], run.stages["whole_hand"]
    assert c.ok and wh.ok, (c.reason, wh.reason)
    assert c.metrics["source"] == "auto" and c.metrics["n_contacts"] == AUTO_TASKS[task]
    # measured apart from the stage: the contacts lie on the surface, keep the limits, and
    # their epsilon is the exact cone's, recomputed here
    from omegaconf import OmegaConf

    cfg = OmegaConf.load(run_dir / "config.yaml")
    obj = ObjectModel.from_config(OmegaConf.to_container(cfg.object, resolve=True))
    a = c.arrays()
    assert np.abs(obj.shape.signed_distance(a["contacts"])).max() < 1e-9
    task_cfg = OmegaConf.to_container(cfg.task, resolve=True)
    goals = run.stages["motion"].arrays()
    g = Grasp.from_task(task_cfg, obj.shape, 8, (goals["goal_pos"], goals["goal_quat"]))
    sc = OmegaConf.to_container(cfg.stage.contacts, resolve=True)
    lim = Limits(sc["approach_deg"], sc["tip_radius"], sc["table_clearance"], sc["edge_margin"])
    assert lim.allowed(g, a["contacts"], a["normals"]).all()
    eps = g.exact_epsilon(*g.world(a["contacts"], a["normals"]), tol=sc["exact_tol"])
    assert c.metrics["epsilon"] == pytest.approx(eps, rel=1e-9)
    # the floating plan starts from them (the first frame's contacts, object frame)
    plan = run.stages["floating"].arrays()
    hand = ~plan["contact_is_environment"].astype(bool)
    np.testing.assert_allclose(plan["contact_pos_local"][0, hand], a["contacts"], atol=2e-3)
    # the report shows the choice: its figure, its epsilon and the pinning override
    html = (run_dir / "report.html").read_text()
    assert "contacts.png" in html and "contacts.json" in html
    assert f"<th>epsilon</th><td class=\"num\">{c.metrics['epsilon']:.4g}</td>" in html
    pin = json.loads((run_dir / "contacts" / "contacts.json").read_text())
    assert pin["override"].startswith("task.contacts=[[")
