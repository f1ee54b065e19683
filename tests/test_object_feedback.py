"""The track controller's object-pose feedback (stages.lib.physics.object_feedback): the corrective
wrench points back to the plan and its integral is bounded; the forces that carry it have
that net wrench and leave out what the fingertips cannot push; the pinch pairs change no
wrench and bring forces inside their cones; the cone scaling is the largest that keeps
them there; and in the loop, the integral takes out a steady push that joint-space PD
alone leaves standing."""
from __future__ import annotations

import numpy as np
import pytest

from stages.lib.geometry import so3
from stages.lib.physics.object_feedback import ObjectFeedback, cone_scale, distribute, pinch

from tests.test_simulate import CENTRE, MASS, hold, held_scene

mujoco = pytest.importorskip("mujoco")

PARAMS = {"omega": 60.0, "xi": 0.7, "integral_time": 0.3, "force_max": 3.0,
          "moment_max": 0.1, "friction_margin": 0.8, "period": 0.001}


def still_plan(scene, q: np.ndarray, seconds: float) -> dict[str, np.ndarray]:
    n = len(scene.hand.fingers)
    return {"t": np.array([0.0, seconds]), "q": np.stack([q, q]),
            "object_pos": np.stack([CENTRE, CENTRE]),
            "object_quat": np.stack([so3.identity(), so3.identity()]),
            "contact_c": np.ones((2, n)), "contact_is_environment": np.zeros(n, bool),
            "finger_of_contact": np.arange(n)}


def grasp_map(r: np.ndarray) -> np.ndarray:
    return np.concatenate([np.hstack([np.eye(3)] * len(r)),
                           np.hstack([so3.skew(ri) for ri in r])])


def test_the_wrench_points_back_to_the_plan_and_its_integral_is_bounded():
    scene, q, _ = held_scene()
    fb = ObjectFeedback.from_plan(still_plan(scene, q, 1.0), scene, PARAMS, 0.8)
    assert np.allclose(fb.K[:3], MASS * 60.0**2)
    W, _ = fb.wrench(0.0, CENTRE, so3.identity(), np.zeros(3), np.zeros(3))
    assert np.allclose(W, 0.0)
    off = CENTRE + np.array([0.002, 0.0, 0.0])
    turned = so3.from_axis_angle(np.array([0.0, 0.0, 1.0]), 0.05)
    W, _ = fb.wrench(0.01, off, turned, np.zeros(3), np.zeros(3))
    assert W[0] < 0 and abs(W[1]) < 1e-12 and W[5] < 0  # back along x, back about z
    moving = fb.wrench(0.02, CENTRE, so3.identity(), np.array([0.0, 0.1, 0.0]), np.zeros(3))
    assert moving[0][1] < 0  # damping opposes the velocity
    # held 5 mm off for 10 s: the integral alone asks for no more than the limit
    for k in range(1000):
        W, _ = fb.wrench(0.03 + 0.01 * k, CENTRE + np.array([0.005, 0, 0]), so3.identity(),
                         np.zeros(3), np.zeros(3))
    assert abs(fb.Ki[0] * fb.integral[0]) <= PARAMS["force_max"] + 1e-12
    assert np.all(np.abs(W) <= fb.wrench_max)


def test_the_reference_is_the_plans_slerp_and_its_rate():
    scene, q, _ = held_scene()
    plan = still_plan(scene, q, 1.0)
    end = so3.from_axis_angle(np.array([1.0, 1.0, 0.0]), 0.8)
    plan["object_quat"] = np.stack([so3.identity(), end])
    plan["object_pos"] = np.stack([CENTRE, CENTRE + 0.01])
    fb = ObjectFeedback.from_plan(plan, scene, PARAMS, 0.8)
    p, quat, v, w, _ = fb.reference(0.25)
    assert np.allclose(p, CENTRE + 0.0025)
    assert np.allclose(quat, so3.slerp(so3.identity(), end, 0.25), atol=1e-12)
    assert np.allclose(v, 0.01) and np.allclose(w, so3.log(end))
    assert np.allclose(fb.reference(2.0)[2:4], 0.0)  # at rest after the plan


def test_the_forces_carry_the_wrench_and_leave_out_the_pinch_axis():
    rng = np.random.default_rng(5)
    r = rng.normal(size=(3, 3)) * 0.03
    W = np.array([0.2, -0.1, 0.3, 0.004, -0.002, 0.001])
    F = distribute(r, W)
    assert np.allclose(grasp_map(r) @ F.ravel(), W, atol=1e-12)
    # two fingertips cannot turn the object about the line through them: that part of the
    # wrench is left out, and what they can do is still done
    r2 = np.array([[0.03, 0.0, 0.0], [-0.03, 0.0, 0.0]])
    W2 = np.array([0.0, 0.1, 0.0, 0.05, 0.0, 0.003])
    F2 = distribute(r2, W2)
    got = grasp_map(r2) @ F2.ravel()
    assert abs(got[3]) < 1e-12 and np.allclose(got[[1, 5]], W2[[1, 5]])
    assert np.abs(F2).max() < 0.2


def test_a_pinch_changes_no_wrench_and_brings_the_forces_inside_their_cones():
    x = np.array([[0.03, 0.0, 0.0], [-0.03, 0.0, 0.0], [0.0, 0.03, 0.0]])
    n = -x / 0.03  # inward normals
    f = 0.5 * n + np.array([[0.0, 0.0, 0.6], [0.0, 0.0, 0.6], [0.0, 0.0, 0.0]])
    mu = 0.5
    P = pinch(f, x, n, mu, limit=3.0)
    assert np.allclose(P.sum(axis=0), 0.0) and np.allclose(np.cross(x, P).sum(axis=0), 0.0)
    g = f + P
    gn = np.einsum("ij,ij->i", g, n)
    gt = np.linalg.norm(g - gn[:, None] * n, axis=1)
    assert np.all(gt <= mu * gn + 1e-9)
    # both fingers of the pair lack 0.7 N (0.6 / 0.5 - 0.5) and both press: 1.4 N more each
    assert np.allclose(gn, [1.9, 1.9, 0.5], atol=1e-9)
    assert np.abs(pinch(f, x, n, mu, limit=0.1, rounds=1)).max() <= 0.2 + 1e-12
    assert np.allclose(pinch(0.5 * n, x, n, mu, limit=3.0), 0.0)  # inside already


def test_the_cone_scale_is_the_largest_that_keeps_every_force_inside():
    n = np.array([[1.0, 0.0, 0.0]])
    f = np.array([[1.0, 0.0, 0.0]])
    F = np.array([[0.0, 1.0, 0.0]])
    assert cone_scale(f, F, n, 2.0) == 1.0
    a = cone_scale(f, F, n, 0.5)  # |a| <= 0.5: exactly half the correction
    assert a == pytest.approx(0.5, rel=1e-9) and a <= 0.5
    assert cone_scale(np.array([[1.0, 1.0, 0.0]]), F, n, 0.5) == 0.0  # outside already
    # on the edge, and a correction that first moves it inside, then out the other side
    edge = np.array([[1.0, -0.5, 0.0]])
    assert cone_scale(edge, F, n, 0.5) == 1.0  # to the other edge, exactly
    assert cone_scale(edge, 2 * F, n, 0.5) == pytest.approx(0.5, rel=1e-9)


def test_the_cone_scale_is_what_a_fine_bisection_finds():
    """The closed form against a bisection to 2^-40 on random grasps: forces inside their
    cones, corrections that may leave them (through the side or past the apex)."""
    rng = np.random.default_rng(5)
    for _ in range(300):
        N, mu = int(rng.integers(2, 5)), float(rng.uniform(0.2, 1.0))
        n = rng.normal(size=(N, 3))
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        t = rng.normal(size=(N, 3))
        t -= np.einsum("ij,ij->i", t, n)[:, None] * n
        t /= np.linalg.norm(t, axis=1, keepdims=True)
        fn = rng.uniform(0.1, 2.0, N)
        f = fn[:, None] * n + (rng.uniform(0, 0.99, N) * mu * fn)[:, None] * t
        F = rng.normal(scale=rng.choice([0.1, 1.0, 5.0]), size=(N, 3))

        def inside(a):
            g = f + a * F
            gn = np.einsum("ij,ij->i", g, n)
            return np.all(np.linalg.norm(g - gn[:, None] * n, axis=1) <= mu * gn)

        lo, hi = 0.0, 1.0
        if inside(1.0):
            lo = 1.0
        else:
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if inside(mid) else (lo, mid)
        a = cone_scale(f, F, n, mu)
        assert a == pytest.approx(lo, abs=1e-9) and inside(a)


def test_the_integral_takes_out_the_offset_that_the_joint_pd_leaves():
    def offset(feedback: bool) -> float:
        # the held ball sags under its weight and a sideways push by what the fingers'
        # position gains let it
        scene, q, tau = held_scene()
        scene.data.xfrc_applied[scene.object_body] = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        fb = (ObjectFeedback.from_plan(still_plan(scene, q, 1.5), scene, PARAMS, 0.8)
              if feedback else None)
        sim = hold(scene, q, tau, 1.5, feedback=fb)
        return float(np.linalg.norm(sim["object_pos"][-1] - CENTRE))

    loose, held = offset(False), offset(True)
    assert loose > 1e-4
    assert held < 0.3 * loose, (held, loose)


def test_the_reference_sampled_on_the_step_grid_is_the_plan_at_each_time():
    scene, q, _ = held_scene()
    plan = still_plan(scene, q, 0.3)
    plan["t"] = np.array([0.0, 0.1, 0.3])
    plan["q"] = np.stack([q, q, q])
    plan["object_pos"] = CENTRE + np.array([[0, 0, 0], [0.01, 0, 0], [0.01, 0.02, 0]])
    plan["object_quat"] = so3.exp(np.array([[0, 0, 0], [0, 0, 0.3], [0.2, 0, 0.5]]))
    plan["contact_c"] = np.ones((3, len(scene.hand.fingers)))
    fb = ObjectFeedback.from_plan(plan, scene, PARAMS, 0.8)
    dt = float(scene.model.opt.timestep)
    for t in (0.0, 0.05, 0.1, 0.1 + 1e-4, 0.2, 0.299, 0.4):
        want, got = fb.reference(t), fb._reference_at(t, dt)
        for a, b in zip(want[:4], got[:4]):
            assert np.allclose(a, b)
        assert want[4] == got[4]
    # the slerp between frames: halfway, half the interval's rotation
    p, quat, v, w, k = fb.reference(0.05)
    assert np.allclose(so3.log(quat), [0, 0, 0.15]) and np.allclose(w, [0, 0, 3.0])
    assert np.allclose(v, [0.1, 0, 0])
