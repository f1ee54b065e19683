"""The perturbation set, the perturbed scene, the noisy drives, the refinement's search space
and the figures of a batch of runs (stages.lib.physics.perturb, trial, robust, search_space)."""
from __future__ import annotations

import numpy as np
import pytest

from stages.lib.geometry import so3
from stages.lib.hands.kinematics import finger_fk
from stages.lib.hands.morphology import random_hand
from stages.lib.physics import robust
from stages.lib.physics.loop import MAX_POS_TOL, MAX_ROT_TOL_DEG
from stages.lib.physics.perturb import AXES, Perturbation, draw, n_links, perturbed_hand
from stages.lib.physics.search_space import Space
from stages.lib.physics.trial import NoisyDrives, Setup, scene_for

SET = {"samples": 40, "seed": 3, "mass": [0.8, 1.2], "friction": [0.6, 1.2],
       "position": 0.003, "rotation_deg": 3.0, "tip_radius": 0.0005, "link_length": 0.0005,
       "torque_noise": 0.02}
SCENE = {"timestep": 0.001, "impratio": 10.0, "noslip_iterations": 20,
         "solref": [0.005, 1.0], "solimp": [0.95, 0.99, 0.001, 0.5, 2.0],
         "armature": 2e-3, "damping": 1e-3}


def test_a_set_is_a_function_of_its_seed_and_stays_in_its_ranges():
    a, b = draw(SET, 40, 7, 9), draw(SET, 40, 7, 9)
    assert a == b
    assert a != draw(SET, 40, 8, 9)
    m = np.array([p.mass_scale for p in a])
    f = np.array([p.friction_scale for p in a])
    dp = np.array([p.offset_pos for p in a])
    dr = np.array([p.offset_rot for p in a])
    dl = np.array([p.link_length for p in a])
    assert m.min() >= 0.8 and m.max() <= 1.2 and np.ptp(m) > 0.3
    assert f.min() >= 0.6 and f.max() <= 1.2 and np.ptp(f) > 0.4
    # the start offsets within a ball, filling it
    r, ang = np.linalg.norm(dp, axis=1), np.linalg.norm(dr, axis=1)
    assert r.max() <= 0.003 and r.max() > 0.0025 and np.median(r) > 0.002
    assert ang.max() <= np.radians(3.0) + 1e-15 and ang.max() > np.radians(2.5)
    assert np.abs(dp / r[:, None]).mean(axis=0) == pytest.approx([0.5] * 3, abs=0.15)
    assert dl.shape == (40, 9) and np.abs(dl).max() <= 0.0005
    assert all(abs(p.tip_radius) <= 0.0005 and p.torque_noise == 0.02 for p in a)
    assert len({p.noise_seed for p in a}) == 40
    v = a[0].axis_values()
    assert list(v) == list(AXES)
    assert v["position"] == pytest.approx(np.linalg.norm(dp[0]))


def test_the_held_out_and_training_draws_are_disjoint_streams_of_one_seed():
    held = robust.perturbation_set(SET, 6)
    train = robust.perturbation_set(SET, 6, robust.TRAINING, n=12)
    assert held == robust.perturbation_set(SET, 6) and len(held) == 40
    masses = {p.mass_scale for p in held}
    assert not masses & {p.mass_scale for p in train}
    assert robust.perturbation_set({**SET, "seed": 4}, 6) != held
    # the training draws are a Latin hypercube: one draw in each twelfth of every range
    for values, lo, hi in (([p.mass_scale for p in train], 0.8, 1.2),
                           ([p.friction_scale for p in train], 0.6, 1.2),
                           ([p.tip_radius for p in train], -0.0005, 0.0005)):
        bins = np.floor((np.asarray(values) - lo) / (hi - lo) * 12).astype(int)
        assert sorted(bins) == list(range(12))


def test_a_perturbed_hand_is_built_with_the_draws_tolerances():
    hand = random_hand(np.random.default_rng(0), 3, dofs=[2, 3, 2])
    p = draw(SET, 1, 0, n_links(hand))[0]
    built = perturbed_hand(hand, p)
    dl = np.asarray(p.link_length)
    k = 0
    for f, g in zip(hand.fingers, built.fingers):
        assert g.lengths == pytest.approx(f.lengths + dl[k:k + f.joints])
        assert g.tip_radius == pytest.approx(f.tip_radius + p.tip_radius)
        k += f.joints
        q = np.full(f.dof, 0.3)
        moved = np.linalg.norm(finger_fk(g, q).tip - finger_fk(f, q).tip)
        assert 0 < moved <= np.abs(dl).sum() + 1e-12
    assert perturbed_hand(hand, Perturbation()) is hand


def _setup(hand) -> Setup:
    T = 3
    plan = {"t": np.linspace(0, 1, T), "q": np.zeros((T, hand.nq)),
            "object_pos": np.tile([0.0, 0.0, 0.15], (T, 1)),
            "object_quat": np.tile(so3.identity(), (T, 1))}
    task = {"name": "t", "mu": 0.7, "gravity": True, "table": {"height": 0.0, "mu": 0.4}}
    obj = {"name": "sphere", "shape": "sphere", "radius": 0.03, "density": 500.0}
    return Setup(task, obj, {"scene": SCENE}, plan, hand.to_dict(), np.zeros(3),
                 so3.identity(), [0.7] * 3)


def test_the_perturbed_scene_has_the_draws_mass_friction_start_pose_and_hand():
    import mujoco

    hand = random_hand(np.random.default_rng(1), 3, dofs=[2, 2, 2])
    setup = _setup(hand)
    p = draw(SET, 1, 5, n_links(hand))[0]
    _, nominal = scene_for(setup)
    _, scene = scene_for(setup, p)
    ob = scene.object_body
    assert scene.model.body_mass[ob] == pytest.approx(nominal.model.body_mass[ob]
                                                      * p.mass_scale)
    assert scene.model.body_inertia[ob] == pytest.approx(nominal.model.body_inertia[ob]
                                                         * p.mass_scale)
    og, tg = scene.object_geom, scene.table_geom
    assert scene.model.geom_friction[og, 0] == pytest.approx(0.7 * p.friction_scale)
    assert scene.model.geom_friction[tg, 0] == pytest.approx(0.4 * p.friction_scale)
    pos, quat = scene.object_pose()
    assert pos - [0.0, 0.0, 0.15] == pytest.approx(np.asarray(p.offset_pos), abs=1e-12)
    assert so3.log(so3.mul(quat, so3.conj(so3.identity()))) == pytest.approx(
        np.asarray(p.offset_rot), abs=1e-9)
    # the fingertips where the perturbed hand's kinematics put them, not the nominal one's
    q = np.full(hand.nq, 0.2)
    scene.set_hand(q)
    mujoco.mj_forward(scene.model, scene.data)
    built = perturbed_hand(hand, p)
    for i, (f, s) in enumerate(zip(built.fingers, built.q_slices())):
        assert scene.data.site_xpos[scene.tip_sites[i]] == pytest.approx(
            np.ravel(finger_fk(f, q[s]).tip), abs=1e-9)


def test_noisy_drives_add_seeded_white_noise_of_the_stated_size():
    class Zero:
        last = {"w": np.zeros(1)}

        def __call__(self, t, scene):
            return np.zeros(3)

    std = np.array([0.01, 0.1, 1.0])
    a = NoisyDrives(Zero(), std, seed=4)
    x = np.array([a(0.0, None) for _ in range(20000)])
    assert x.std(axis=0) == pytest.approx(std, rel=0.03)
    assert np.all(np.abs(x.mean(axis=0)) < 4 * std / np.sqrt(20000))
    assert np.corrcoef(x[1:, 2], x[:-1, 2])[0, 1] == pytest.approx(0.0, abs=0.03)
    b = NoisyDrives(Zero(), std, seed=4)
    assert np.array([b(0.0, None) for _ in range(5)]) == pytest.approx(x[:5])
    assert a.last is Zero.last


def test_the_search_space_maps_the_unit_cube_onto_the_ranges():
    space = Space([{"path": "track.damping_ratio", "low": 1.0, "high": 6.0},
                   {"path": "track.squeeze.normal_min", "low": 0.1, "high": 2.0, "log": True}])
    params = {"track": {"damping_ratio": 3.0, "squeeze": {"normal_min": 0.3, "x": 1}}}
    x0 = space.unit(params)
    assert x0 == pytest.approx([0.4, np.log(3.0) / np.log(20.0)])
    assert space.values(x0) == pytest.approx([3.0, 0.3])
    assert space.values([0.0, 1.0]) == pytest.approx([1.0, 2.0])
    assert space.values([0.5, 0.5])[1] == pytest.approx(np.sqrt(0.2))  # geometric middle
    assert space.values([-1.0, 2.0]) == pytest.approx([1.0, 2.0])  # clipped
    out = space.settings(params, [1.0, 0.0])
    assert out["track"] == {"damping_ratio": 6.0, "squeeze": {"normal_min": 0.1, "x": 1}}
    assert params["track"]["damping_ratio"] == 3.0  # the nominal settings untouched


def _run(success: bool, pos: float, rot: float, cause: str = "") -> dict:
    return {"success": success, "position_error_max": pos, "orientation_error_max_deg": rot,
            "dropped": cause.startswith("dropped"), "cause": cause}


def test_the_cost_and_summary_of_a_batch_of_runs():
    outs = [_run(True, 0.5 * MAX_POS_TOL, 1.0), _run(True, 0.001, 0.5 * MAX_ROT_TOL_DEG),
            _run(False, 10.0, 170.0, "dropped (no finger ...)"),
            _run(False, 0.02, 3.0, "slip: object off the plan by 20 mm"),
            _run(False, float("nan"), float("nan"), "needs at least 3 fingers")]
    # failure rate 3/5; errors over the bar: 0.5, 0.5, capped 2, 20/15, missing = cap
    errors = [0.5, 0.5, robust.ERROR_CAP, 0.02 / MAX_POS_TOL, robust.ERROR_CAP]
    assert robust.cost(outs, 0.2) == pytest.approx(0.6 + 0.2 * np.mean(errors))
    assert robust.cost(outs, 0.0) == pytest.approx(0.6)
    s = robust.summary(outs)
    assert s["success_rate"] == pytest.approx(0.4) and s["failures"] == 3
    assert (s["failed_dropped"], s["failed_slip"], s["failed_other"]) == (1, 1, 1)
    assert s["position_error_max"] == np.inf  # a run without figures is not hidden
    assert s["position_error_p50"] == pytest.approx(0.02)
    assert robust.summary(outs, prefix="after_")["after_failures"] == 3
