"""Grasp quality: known grasps, the exact cone against fine pyramids, optimal forces against
their constraints, and joint torques against virtual work."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from stages.grasp_quality.analysis import balance_matrix, required_wrenches
from stages.grasp_quality.forces import GraspForces
from stages.lib.grasp_analysis.wrench import (exact_epsilon, l1_quality, linf_epsilon,
                                 linf_quality, pyramid_edges, support, wrench_maps,
                                 wrenches)


def tetrahedron(radius: float = 0.04):
    """Four contacts on a sphere at the vertices of a regular tetrahedron."""
    v = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], dtype=float)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    return radius * v, -v  # points, inward normals


def quality(points, normals, mu, m=8, length=0.04):
    G = wrench_maps(points, np.zeros(3), length)
    W = wrenches(G, pyramid_edges(normals, np.full(len(points), mu), m))
    return G, W


def test_tetrahedron_on_a_sphere_is_force_closure():
    P, n = tetrahedron()
    G, W = quality(P, n, 0.5)
    q1 = l1_quality(W)
    assert q1.force_closure and q1.epsilon > 0 and q1.volume > 0
    assert linf_epsilon(W, q1.directions) >= q1.epsilon  # L-inf holds the L1 set


def test_linf_epsilon_from_the_support_function_matches_the_minkowski_hull():
    rng = np.random.default_rng(4)
    P, n = tetrahedron()
    n = n + 0.2 * rng.normal(size=n.shape)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    G, W = quality(P[:3], n[:3], 0.7, m=4)  # small enough for the exact hull
    W = np.concatenate([W, quality(P[3:], n[3:], 0.7, m=4)[1]])
    hull = linf_quality(W)
    assert hull.force_closure
    assert abs(linf_epsilon(W, l1_quality(W).directions) - hull.epsilon) <= 1e-6 * hull.epsilon


def test_two_antipodal_point_contacts_are_no_force_closure_and_do_not_crash():
    P = np.array([[0.04, 0, 0], [-0.04, 0, 0]])
    n = -P / 0.04
    G, W = quality(P, n, 0.8)
    for q in (l1_quality(W), linf_quality(W)):
        assert q.epsilon == 0.0 and not q.force_closure
    assert linf_epsilon(W, l1_quality(W).directions) == 0.0
    assert exact_epsilon(G, n, np.full(2, 0.8)).epsilon == 0.0


def test_three_frictionless_contacts_are_no_force_closure():
    P, n = tetrahedron()
    G, W = quality(P[:3], n[:3], 0.0, m=4)
    assert not l1_quality(W).force_closure and l1_quality(W).epsilon == 0.0


def test_box_pinched_on_opposite_faces():
    h = 0.03
    P = np.array([[h, 0.0, 0.0], [-h, 0.0, 0.0]])
    n = np.array([[-1.0, 0, 0], [1.0, 0, 0]])
    _, W = quality(P, n, 0.5)
    # two point contacts cannot resist a torque about the line joining them
    assert not l1_quality(W).force_closure
    # a third contact on the bottom face, off that line, closes the grasp
    P3 = np.vstack([P, [[0.01, 0.01, -h]]])
    n3 = np.vstack([n, [[0.0, 0.0, 1.0]]])
    _, W3 = quality(P3, n3, 0.5)
    q3 = l1_quality(W3)
    assert q3.force_closure and q3.epsilon > 0


def test_coplanar_points_give_zero():
    assert l1_quality(np.random.default_rng(0).normal(size=(40, 6)) * [1, 1, 1, 1, 1, 0]
                      ).epsilon == 0.0


@pytest.mark.slow
def test_epsilon_rises_with_m_and_meets_the_exact_cone():
    P, n = tetrahedron()
    mu = np.full(4, 0.5)
    G = wrench_maps(P, np.zeros(3), 0.04)
    ex = exact_epsilon(G, n, mu, tol=1e-6)
    eps = [l1_quality(wrenches(G, pyramid_edges(n, mu, m))).epsilon for m in (4, 8, 16, 32, 64)]
    # the inscribed pyramids are nested (each m doubles the last), their epsilons rise
    assert all(b >= a - 1e-12 for a, b in zip(eps, eps[1:]))
    # every pyramid's epsilon is a lower bound, and m = 64 meets the exact cone within 0.5 %
    assert max(eps) <= ex.epsilon * (1 + 1e-9)
    assert abs(eps[-1] - ex.epsilon) <= 5e-3 * ex.epsilon
    # the inscribed pyramid loses at most its worst-case tangential capacity 1 - cos(pi/m)
    for m, e in zip((4, 8), eps):
        assert 0.0 <= 1.0 - e / ex.epsilon <= 1.0 - np.cos(np.pi / m) + 1e-9


def test_support_function_bounds_every_cone_force():
    rng = np.random.default_rng(1)
    P, n = tetrahedron()
    mu = np.full(4, 0.6)
    G = wrench_maps(P, np.zeros(3), 0.04)
    for _ in range(20):
        u = rng.normal(size=6)
        u /= np.linalg.norm(u)
        h = support(G, n, mu, u)
        # a dense sampling of each cone's unit-normal section stays below h, and reaches it
        W = wrenches(G, pyramid_edges(n, mu, 720))
        best = max(0.0, float((W.reshape(-1, 6) @ u).max()))
        assert best <= h + 1e-12 and best >= h - 1e-4 * max(h, 1e-9)


@pytest.mark.parametrize("cone", ["exact", "pyramid"])
def test_optimal_forces_balance_and_keep_every_constraint(cone):
    rng = np.random.default_rng(2)
    P, n = tetrahedron()
    mu = np.full(4, 0.5)
    w = np.concatenate([[0.0, 0.0, 0.98], rng.normal(size=3) * 1e-3])  # hold up 0.1 kg
    JT = rng.normal(size=(6, 12)) * 0.03
    tau_max = np.full(6, 0.3)
    prog = GraspForces(4, mu, 5.0, nq=6, cone=cone)
    sol = prog.solve(balance_matrix(P, np.zeros(3)), w, n, np.ones(4, bool), JT, -tau_max,
                     tau_max)
    f = sol.forces
    assert sol.margin > 0
    G = balance_matrix(P, np.zeros(3))
    assert np.linalg.norm(G @ f.ravel() - w) <= 1e-6 * np.linalg.norm(w)
    fn = np.einsum("ia,ia->i", f, n)
    ft = np.linalg.norm(f - fn[:, None] * n, axis=1)
    s = sol.margin
    if cone == "exact":
        assert np.all(ft <= mu * fn - np.sqrt(1 + mu**2) * s + 1e-6)
    assert np.all(fn <= 5.0 - s + 1e-6)
    tau = JT @ f.ravel()
    rown = np.linalg.norm(JT, axis=1)
    assert np.all(np.abs(tau) <= tau_max - rown * s + 1e-6)
    # the exact cone admits at least the pyramid's margin (the pyramid lies inside it)
    if cone == "exact":
        pyr = GraspForces(4, mu, 5.0, nq=6, cone="pyramid").solve(
            G, w, n, np.ones(4, bool), JT, -tau_max, tau_max)
        assert sol.margin >= pyr.margin - 1e-9


def test_required_wrench_of_a_resting_object_is_its_weight():
    T = 5
    t = np.arange(T) * 0.1
    p = np.zeros((T, 3))
    q = np.tile([0.0, 0.0, 0.0, 1.0], (T, 1))
    w = required_wrenches(t, p, q, 0.2, np.eye(3) * 1e-4, np.array([0, 0, -9.81]))
    assert np.allclose(w, [[0, 0, 0.2 * 9.81, 0, 0, 0]] * T)


@pytest.mark.parametrize("cone", ["exact", "pyramid"])
def test_the_clarabel_standard_form_matches_the_cvxpy_model(cone):
    from stages.grasp_quality.forces import GraspForcesModel

    rng = np.random.default_rng(5)
    P, n = tetrahedron()
    mu = np.full(4, 0.6)
    G = balance_matrix(P, np.zeros(3))
    JT = rng.normal(size=(5, 12)) * 0.03
    tau = np.full(5, 0.2)
    for active in (np.ones(4, bool), np.array([True, True, True, False])):
        w = np.concatenate([[0.1, 0.0, 0.98], rng.normal(size=3) * 1e-3])
        a = GraspForces(4, mu, 4.0, 5, cone).solve(G, w, n, active, JT, -tau, tau)
        b = GraspForcesModel(4, mu, 4.0, 5, cone).solve(G, w, n, active, JT, -tau, tau)
        assert abs(a.margin - b.margin) <= 1e-6 * max(1.0, abs(b.margin))
        assert np.allclose(a.residual, b.residual, atol=1e-7)


@pytest.mark.parametrize("cone", ["exact", "pyramid"])
def test_one_persistent_solver_over_frames_matches_a_fresh_one_per_frame(cone):
    """The stage updates one Clarabel solver's data frame after frame (contacts moving,
    contacts switching off and on, torque rows changing); every frame must give what a
    solver built for that frame alone gives."""
    rng = np.random.default_rng(7)
    P0, n0 = tetrahedron()
    mu = np.full(4, 0.6)
    JT0 = rng.normal(size=(5, 12)) * 0.03
    tau = np.full(5, 0.25)
    kept = GraspForces(4, mu, 4.0, 5, cone)
    actives = [np.ones(4, bool), np.array([True, True, True, False]),
               np.array([False, True, True, True]), np.ones(4, bool)]
    for k in range(12):
        n = n0 + 0.05 * rng.normal(size=n0.shape)
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        P = P0 + 0.002 * rng.normal(size=P0.shape)
        G = balance_matrix(P, np.zeros(3))
        JT = JT0 + 0.005 * rng.normal(size=JT0.shape)
        w = np.concatenate([[0.05, 0.0, 0.98], rng.normal(size=3) * 1e-3])
        active = actives[k % len(actives)]
        a = kept.solve(G, w, n, active, JT, -tau, tau)
        b = GraspForces(4, mu, 4.0, 5, cone).solve(G, w, n, active, JT, -tau, tau)
        assert a.status == b.status
        assert abs(a.margin - b.margin) <= 1e-7 * max(1.0, abs(b.margin))
        assert np.allclose(a.forces, b.forces, atol=1e-6)


def test_unmerged_and_joggled_hulls_agree():
    """The stage's hull goes without merging first (Q0) and joggles (QJ) only where Qhull
    reports a precision error: both give the same epsilon and volume."""
    from scipy.spatial import ConvexHull

    rng = np.random.default_rng(11)
    P0, n0 = tetrahedron()
    mu = np.full(4, 0.6)
    for _ in range(10):
        n = n0 + 0.1 * rng.normal(size=n0.shape)
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        W = wrenches(wrench_maps(P0, np.zeros(3), 0.04), pyramid_edges(n, mu, 8))
        q = l1_quality(W)
        joggled = ConvexHull(W.reshape(-1, 6), qhull_options="QJ")
        eps_j = float((-joggled.equations[:, -1]).min())
        assert q.force_closure
        assert abs(q.epsilon - eps_j) <= 1e-9 * max(eps_j, 1e-12)
        assert abs(q.volume - joggled.volume) <= 1e-8 * joggled.volume


def test_joint_torques_agree_with_virtual_work():
    """tau . dq = sum_k F_k . dp_k: the stage's torque map against central differences of
    the fingertip points, on a reference hand with coupled joints (DLR Hand II)."""
    from omegaconf import OmegaConf

    from pipeline.paths import CONF_DIR
    from stages.lib.geometry import so3
    from stages.grasp_quality.analysis import HandFrames
    from stages.lib.hands.kinematics import finger_fk, tip_point
    from stages.lib.hands.reference import load

    hand = load(OmegaConf.to_container(OmegaConf.load(CONF_DIR / "hand" / "dlr2.yaml")))
    assert any(f.dof < f.joints for f in hand.fingers)  # coupled joints are exercised
    rng = np.random.default_rng(6)
    Rb = so3.to_matrix(so3.normalize(rng.normal(size=4)))
    q = hand.q_min + (hand.q_max - hand.q_min) * rng.uniform(size=hand.nq)
    N = len(hand.fingers)
    u = rng.normal(size=(1, N, 3))
    u *= 0.01 / np.linalg.norm(u, axis=2, keepdims=True)
    hf = HandFrames(hand, Rb, q[None], u, np.arange(N))
    F = rng.normal(size=(N, 3))
    tau = hf.torque_map(0, N) @ F.ravel()

    def work_points(qq):
        pts = []
        for j, (f, s) in enumerate(zip(hand.fingers, hand.q_slices())):
            st = finger_fk(f, qq[None, s])
            pts.append(Rb @ tip_point(st, u[:, j])[0])
        return np.array(pts)

    h = 1e-6
    for a in range(hand.nq):
        dq = np.zeros(hand.nq)
        dq[a] = h
        dp = (work_points(q + dq) - work_points(q - dq)) / (2 * h)
        assert abs(tau[a] - float(np.sum(F * dp))) <= 1e-6 * max(1.0, abs(tau[a]))


def _run(outputs, *overrides):
    from pipeline.app import compose_config
    from pipeline.runner import prepare, run_pipeline

    cfg = compose_config(["profile=ci", f"paths.outputs={outputs}", *overrides])
    return run_pipeline(cfg, prepare(cfg))


def res_entry(res, stage):
    from pathlib import Path

    from pipeline.cache import Entry

    return Entry(stage, res.records[stage].key, Path(res.records[stage].path))


def _load(rec):
    import json
    from pathlib import Path

    entry = Path(rec.path)
    with np.load(entry / "artifact.npz", allow_pickle=False) as z:
        a = {k: z[k] for k in z.files}
    return entry, a, json.loads((entry / "metrics.json").read_text())


@pytest.mark.slow
def test_stage_on_a_whole_hand_plan(catalogue_outputs):
    res = _run(catalogue_outputs, "task=ball_rotate")
    rec = res.records["grasp_quality"]
    assert rec.state in ("computed", "cached"), rec.reason
    entry, g, metrics = _load(rec)
    _, w, _ = _load(res.records["whole_hand"])
    meta = res_entry(res, "whole_hand").meta
    fr = g["frame_index"]
    F, N = len(fr), w["contact_c"].shape[1]
    assert g["optimal_force_world"].shape == (F, N, 3)
    assert g["joint_torque"].shape[0] == F and g["joint_torque"].shape[1] == len(w["q"][0])
    for k in ("epsilon_l1", "epsilon_linf", "volume_l1", "epsilon_exact", "force_closure",
              "force_margin"):
        assert g[k].shape == (F,)
    # the optimal forces supply the plan's wrench, inside their cones and force bound
    req = required_wrenches(w["t"], w["object_pos"], w["object_quat"], meta["mass"],
                            np.asarray(meta["inertia"]), np.asarray(meta["gravity"]))[fr]
    for n, t in enumerate(fr):
        f = g["optimal_force_world"][n]
        G = balance_matrix(w["contact_pos_world"][t], w["object_pos"][t])
        left = G @ f.ravel() - req[n]
        assert np.allclose(left, -g["balance_residual"][n], atol=1e-6)  # solver tolerance
        act = w["contact_c"][t] > 0.5
        nin = -w["contact_normal_world"][t]
        fn = np.einsum("ia,ia->i", f, nin)
        ft = np.linalg.norm(f - fn[:, None] * nin, axis=1)
        mu = np.asarray(meta["contact_mu"])
        assert np.all(ft[act] <= mu[act] * fn[act] + 1e-6) and np.all(fn <= 10.0 + 1e-6)
        assert np.abs(f[~act]).max(initial=0.0) <= 1e-9
    # exact balance wherever the plan itself is balanced exactly (every frame with 3 contacts)
    three = w["contact_c"][fr].sum(axis=1) >= 3
    rel = np.linalg.norm(g["balance_residual"], axis=1) / np.linalg.norm(req, axis=1)
    assert rel[three].max() <= 1e-6
    # the optimal forces' joint torques, recomputed from the hand, within the limits
    from stages.grasp_quality.stage import _hand

    hand = _hand(res_entry(res, "whole_hand"), w)
    for n, t in enumerate(fr):
        tau = hand.torque_map(int(t), N) @ g["optimal_force_world"][n].ravel()
        assert np.allclose(tau, g["joint_torque"][n], atol=1e-9)
        assert np.all(np.abs(tau) <= hand.hand.tau_max * (1 + 1e-6))
    assert metrics["peak_torque_ratio"] <= 1.0 + 1e-6
    # the frames with three contacts are in force closure
    assert g["force_closure"][three].all()
    assert (entry / "grasp_quality.png").stat().st_size > 1000


@pytest.mark.slow
def test_stage_on_a_floating_plan_alone(catalogue_outputs):
    res = _run(catalogue_outputs, "task=ball_rotate", "pipeline=floating_grasp")
    assert "synthesis" not in res.records and "whole_hand" not in res.records
    rec = res.records["grasp_quality"]
    assert rec.state in ("computed", "cached"), rec.reason
    _, g, metrics = _load(rec)
    assert metrics["source"] == "floating"
    assert g["joint_torque"].shape == (len(g["frame_index"]), 0)
    fc = g["force_closure"]
    assert fc.any() and np.all(g["epsilon_l1"][fc] > 0) and np.all(g["epsilon_l1"][~fc] == 0)
    assert metrics["frames_without_force_closure"] == int((~fc).sum())


def test_table_forces_stay_in_the_tables_cone(catalogue_outputs):
    """box_push slides a box over the table, on it throughout: its table contacts' optimal
    forces lie in the cone about the table's +z with the table's mu, not about the box's
    corner normals."""
    res = _run(catalogue_outputs, "task=box_push", "pipeline=floating_grasp")
    rec = res.records["grasp_quality"]
    assert rec.state in ("computed", "cached"), rec.reason
    _, g, _ = _load(rec)
    plan = res.records["floating"]
    a = np.load(Path(plan.path) / "artifact.npz", allow_pickle=False)
    meta = json.loads((Path(plan.path) / "meta.json").read_text())
    env = a["contact_is_environment"]
    mu_table = float(meta["contact_mu"][int(np.flatnonzero(env)[0])])
    f = g["optimal_force_world"][:, env]  # (F, n_env, 3)
    active = a["contact_c"][g["frame_index"]][:, env] > 0.5
    assert active.any()
    fn, ft = f[..., 2], np.linalg.norm(f[..., :2], axis=-1)
    assert np.all(fn[active] >= -1e-9)
    assert np.all(ft[active] <= mu_table * fn[active] + 1e-6)
