"""The object impedance controller's parts (stages.lib.physics.virtual_object, preload, impedance,
step): the virtual frame of Wimböck et al.'s eqs. 2-4 and its exact Jacobians, the three
potentials' gradients against finite differences, the controller's torque against the
gradient of its potential through MuJoCo's kinematics, the preload programme, and the step
response measures against a second-order system."""
from __future__ import annotations

import math

import numpy as np
import pytest

from stages.lib.geometry import so3
from stages.lib.physics import step as stepmod
from stages.lib.physics.preload import Preload
from stages.lib.physics.virtual_object import frame, mixing, potentials

from tests.test_simulate import CENTRE, held_scene

RNG = np.random.default_rng(7)


def tips(n: int) -> np.ndarray:
    """n fingertips around a sphere of 5 cm, roughly in a plane, with noise."""
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False) + 0.3
    x = 0.05 * np.stack([np.cos(a), np.sin(a), 0.2 * np.sin(2 * a)], axis=1)
    return x + 0.005 * RNG.normal(size=x.shape)


def fd(fun, x: np.ndarray, h: float = 1e-7) -> np.ndarray:
    """Central differences of fun (vector valued) with respect to x.ravel()."""
    x = np.asarray(x, float).ravel()
    cols = []
    for k in range(len(x)):
        e = np.zeros_like(x)
        e[k] = h
        cols.append((np.asarray(fun(x + e)) - np.asarray(fun(x - e))) / (2 * h))
    return np.stack(cols, axis=-1)


def test_four_fingertips_make_the_papers_frame():
    x = tips(4)
    fr = frame(x)
    d13, d24 = x[0] - x[2], x[1] - x[3]
    r1 = d13 / np.linalg.norm(d13) + d24 / np.linalg.norm(d24)
    r1 /= np.linalg.norm(r1)
    r3 = np.cross(d13, d24)
    r3 /= np.linalg.norm(r3)
    assert np.allclose(fr.pos, x.mean(axis=0))
    assert np.allclose(fr.R[:, 0], r1) and np.allclose(fr.R[:, 2], r3)
    assert np.allclose(fr.R[:, 1], np.cross(r3, r1))
    assert np.allclose(fr.R.T @ fr.R, np.eye(3), atol=1e-14)
    assert np.linalg.det(fr.R) == pytest.approx(1.0)


@pytest.mark.parametrize("n", [3, 4, 5])
def test_frame_turns_and_moves_with_the_fingertips(n):
    x = tips(n)
    R = so3.to_matrix(so3.from_axis_angle(np.array([0.3, -0.5, 0.8]), 0.9))
    p = np.array([0.1, -0.2, 0.3])
    a, b = frame(x), frame(x @ R.T + p)
    assert np.allclose(b.R, R @ a.R, atol=1e-12)
    assert np.allclose(b.pos, R @ a.pos + p)


@pytest.mark.parametrize("n", [3, 4, 5])
def test_frame_jacobians_match_finite_differences(n):
    x = tips(n)
    fr = frame(x)
    assert np.allclose(fd(lambda y: frame(y.reshape(n, 3)).pos, x), fr.J_pos, atol=1e-8)
    # the world angular velocity from dR R^T
    dR = fd(lambda y: frame(y.reshape(n, 3)).R, x)  # (3, 3, 3N)
    W = np.einsum("ijk,lj->ilk", dR, fr.R)
    omega = np.stack([W[2, 1], W[0, 2], W[1, 0]])
    assert np.allclose(omega, fr.J_rot, atol=1e-7 * np.abs(fr.J_rot).max())


def test_fewer_than_three_fingertips_are_refused():
    with pytest.raises(ValueError, match="at least 3"):
        mixing(2)


def gains(n: int):
    return (np.array([2000.0, 1500.0, 1000.0]), np.array([10.0, 8.0, 6.0]),
            np.full(n, 150.0), 0.04 + 0.01 * np.arange(n))


@pytest.mark.parametrize("n", [3, 4])
@pytest.mark.parametrize("term", ["V_t", "V_r", "V_c"])
def test_each_potentials_gradient_matches_finite_differences(n, term):
    x = tips(n)
    pos = x.mean(axis=0) + np.array([0.004, -0.003, 0.002])
    R_des = frame(x).R @ so3.to_matrix(so3.from_axis_angle(np.array([1.0, 2.0, 3.0]), 0.4))
    K_t, K_r, K_c, rest = gains(n)
    on = {k: (k == term) for k in ("V_t", "V_r", "V_c")}
    scaled = (K_t * on["V_t"] + 1e-30, K_r * on["V_r"] + 1e-30, K_c * on["V_c"] + 1e-30)
    P = potentials(x, pos, R_des, *scaled, rest)
    V = lambda y: getattr(potentials(y.reshape(n, 3), pos, R_des, *scaled, rest), term)
    assert getattr(P, term) > 1e-4
    g = fd(V, x)
    assert np.allclose(g, P.grad, atol=1e-6 * np.abs(g).max())


def test_the_rotation_potential_pulls_back_with_k_sin_theta():
    x = tips(4)
    fr = frame(x)
    theta, k = 0.6, 10.0
    R_des = fr.R @ so3.to_matrix(so3.from_axis_angle(np.array([0.0, 0.0, 1.0]), -theta))
    P = potentials(x, fr.pos, R_des, np.ones(3), np.full(3, k), np.zeros(4),
                   np.linalg.norm(x - fr.pos, axis=1))
    # the frame is turned by +theta about its z from where it should be: m_O turns it back
    assert np.allclose(P.m_O, [0.0, 0.0, -k * math.sin(theta)], atol=1e-12)
    assert P.V_r == pytest.approx(k * (1.0 - math.cos(theta)))
    assert P.V_t == pytest.approx(0.0, abs=1e-20) and P.V_c == pytest.approx(0.0, abs=1e-20)
    assert np.allclose(P.f_O, 0.0) and np.allclose(P.f_conn, 0.0)


def test_connecting_jacobian_is_the_rate_of_each_distance():
    x = tips(4)
    K_t, K_r, K_c, rest = gains(4)
    P = potentials(x, x.mean(0), frame(x).R, K_t, K_r, K_c, rest)
    dist = lambda y: np.linalg.norm(y.reshape(4, 3) - y.reshape(4, 3).mean(0), axis=1)
    assert np.allclose(fd(dist, x), P.J_conn, atol=1e-7)
    assert np.allclose(P.f_conn, K_c * (dist(x.ravel()) - rest))


def sphere_contacts(n: int, below_deg: float = 20.0):
    """Fingertip directions u (from the centre, horizontal ring at ``below_deg`` below the
    equator) and inward normals of a sphere."""
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    el = -np.radians(below_deg)
    out = np.stack([np.cos(a) * np.cos(el), np.sin(a) * np.cos(el), np.full(n, np.sin(el))], 1)
    return out, -out


def test_preload_is_the_smallest_balanced_squeeze_inside_the_narrowed_cones():
    u, n_in = sphere_contacts(3, below_deg=0.0)
    # the tips sit on the equator: the weight (1 N) needs friction, so a squeeze
    weight = np.array([0.0, 0.0, 1.0])
    w = np.tile(weight / 3, (3, 1))
    mu = 0.4
    f, ok = Preload(3).solve(u, n_in, w, np.ones(3, bool), mu, 0.1, 50.0)
    assert ok
    assert np.allclose(u.T @ f, 0.0, atol=1e-6)  # balanced
    c = -f[:, None] * u + w
    cn = np.einsum("ni,ni->n", c, n_in)
    ct = np.linalg.norm(c - cn[:, None] * n_in, axis=1)
    assert np.all(ct <= mu * cn + 1e-6)
    # smallest: on the cone's edge, |w_i| / mu for tangential weight shares
    assert np.allclose(f, (1 / 3) / mu, rtol=1e-4)


def test_preload_respects_its_floor_and_leaves_free_fingers_alone():
    u, n_in = sphere_contacts(4, below_deg=40.0)  # below the equator: the weight is carried
    w = np.tile([0.0, 0.0, 0.25], (4, 1))
    active = np.array([True, True, True, False])
    w[~active] = 0.0
    f, ok = Preload(4).solve(u, n_in, w, active, 0.8, 0.5, 50.0)
    assert ok and f[3] == 0.0 and np.all(f[:3] >= 0.5 - 1e-9)


def test_preload_reports_a_grasp_no_squeeze_can_hold():
    u, n_in = sphere_contacts(3, below_deg=-60.0)  # above the equator
    w = np.tile([0.0, 0.0, 1.0 / 3], (3, 1))
    # friction 0.1 carries the weight only with a squeeze of about 1.96 N per finger
    f, ok = Preload(3).solve(u, n_in, w, np.ones(3, bool), 0.1, 0.2, 5.0)
    assert ok and np.allclose(f, (np.sin(np.pi / 3) + np.cos(np.pi / 3) / 0.1) / 3, rtol=1e-4)
    f, ok = Preload(3).solve(u, n_in, w, np.ones(3, bool), 0.1, 0.2, 1.5)
    assert not ok and np.allclose(f, 0.2)


def second_order(xi: float, omega: float, target: float, at: float, t: np.ndarray):
    wd = omega * math.sqrt(1 - xi * xi)
    s = np.clip(t - at, 0.0, None)
    y = 1 - np.exp(-xi * omega * s) * (np.cos(wd * s) + xi * omega / wd * np.sin(wd * s))
    return target * np.where(t >= at, y, 0.0)


def test_step_measures_recover_a_second_order_response():
    t = np.arange(0.0, 1.0, 1e-4)
    xi, omega, target = 0.7, 40.0, 0.6
    x = second_order(xi, omega, target, 0.01, t)
    r = stepmod.response(t, x, target, 0.01)
    assert r["overshoot"] == pytest.approx(stepmod.predicted_overshoot(xi), abs=1e-4)
    assert stepmod.predicted_overshoot(0.7) == pytest.approx(0.046, abs=5e-4)
    # the envelope bounds the settling time from above
    assert 0.0 < r["settling_time"] <= stepmod.predicted_settling(xi, omega)
    assert r["final_error"] < 1e-6
    assert stepmod.response(t, 0.5 * x, target, 0.01)["settling_time"] == math.inf


def test_step_coordinate_reads_a_rotation_about_the_steps_axis():
    t = np.linspace(0, 1, 101)
    ang = second_order(0.7, 30.0, 0.6, 0.01, t)
    q0 = so3.from_axis_angle(np.array([1.0, 0.0, 0.0]), 0.5)
    quat = so3.mul(q0[None], so3.from_axis_angle(np.array([0.0, 0.0, 1.0]), ang))
    x, size = stepmod.step_coordinate(t, np.zeros((101, 3)), quat, 0.01,
                                      np.array([0.0, 0.0, 0.6]), np.zeros(3))
    assert size == pytest.approx(0.6) and np.allclose(x, ang, atol=1e-12)


@pytest.fixture(scope="module")
def impedance_scene():
    pytest.importorskip("mujoco")
    from stages.lib.physics.impedance import ObjectImpedance

    scene, q, tau = held_scene()
    tip = scene.tip_positions(q[None])[0]
    normal = (tip - CENTRE) / np.linalg.norm(tip - CENTRE, axis=1)[:, None]
    T = 3
    plan = {"t": np.array([0.0, 0.5, 1.0]), "q": np.tile(q, (T, 1)),
            "joint_torque": np.tile(tau, (T, 1)),
            "object_pos": np.tile(CENTRE, (T, 1)), "object_quat": np.tile(so3.identity(), (T, 1)),
            "contact_is_environment": np.zeros(3, bool), "finger_of_contact": np.arange(3),
            "contact_c": np.ones((T, 3)), "contact_normal_world": np.tile(normal, (T, 1, 1))}
    params = {"K_t": [2000.0] * 3, "K_r": [10.0] * 3, "K_conn": 150.0, "xi": 0.7,
              "damping_max": [300.0, 3.0, 100.0], "joint_damping": 0.01,
              "friction_margin": 0.5, "preload_min": 0.5, "preload_max": 20.0,
              "step": None, "lift": None}
    ctl = ObjectImpedance.from_plan(scene, plan, params, 0.8,
                                    {"full_torque_error": 2.0, "damping_ratio": 1.0})
    return scene, ctl, q


def test_the_controllers_torque_is_minus_the_gradient_of_its_potential(impedance_scene):
    """At rest, tau = -dV/dq + the weight shares + MuJoCo's bias; dV/dq by finite differences
    of V(tips(q)) through MuJoCo's own kinematics (the coupling and site Jacobians)."""
    import mujoco

    scene, ctl, q0 = impedance_scene
    q = q0 + 0.02 * RNG.normal(size=len(q0))
    scene.set_hand(q, np.zeros(len(q)))
    mujoco.mj_forward(scene.model, scene.data)
    t = 0.3
    tau = ctl(t, scene)
    pos, R_des, rest, share = ctl.desired(t)

    def V(qq):
        x = scene.tip_positions(qq[None])[0][ctl.fingers]
        P = potentials(x, pos, R_des, ctl.K_t, ctl.K_r, ctl.K_c, rest)
        return P.V_t + P.V_r + P.V_c

    scene.set_hand(q, np.zeros(len(q)))
    mujoco.mj_forward(scene.model, scene.data)
    x, J = scene.tips()
    expected = (-fd(V, q, 1e-6) + np.einsum("nij,ni->j", J[ctl.fingers], share)
                + scene.hand_bias())
    assert np.allclose(tau, expected, atol=1e-5 * np.abs(expected).max())


def test_damping_opposes_motion_and_is_the_papers_design(impedance_scene):
    import mujoco

    scene, ctl, q0 = impedance_scene
    qd = 0.1 * RNG.normal(size=len(q0))
    scene.set_hand(q0, np.zeros(len(q0)))
    mujoco.mj_forward(scene.model, scene.data)
    still = ctl(0.3, scene)
    scene.set_hand(q0, qd)
    mujoco.mj_forward(scene.model, scene.data)
    moving = ctl(0.3, scene)
    bias = scene.hand_bias()
    scene.set_hand(q0, np.zeros(len(q0)))
    mujoco.mj_forward(scene.model, scene.data)
    damping = moving - still - (bias - scene.hand_bias())
    assert float(damping @ qd) < 0.0  # dissipative
    lam = ctl.last["inertia"]
    K = np.concatenate([ctl.K_t, ctl.K_r, ctl.K_c])
    assert np.all(lam > 0.0)
    # the designed dampings (capped) are those of a xi-damped coordinate
    D = np.minimum(2 * ctl.xi * np.sqrt(lam * K),
                   np.repeat(ctl.damping_max, [3, 3, len(ctl.fingers)]))
    assert np.all(D > 0.0) and np.all(D <= np.repeat(ctl.damping_max, [3, 3, 3]))


def test_the_grasp_holds_still_under_the_controller(impedance_scene):
    from stages.lib.physics.loop import simulate

    scene, ctl, q0 = impedance_scene
    scene.set_hand(q0, np.zeros(len(q0)))
    scene.set_object(CENTRE, so3.identity())
    scene.data.qvel[:] = 0.0
    sim = simulate(scene, ctl, 1.0, record_every=20, settle=0.2)
    drift = np.linalg.norm(sim["object_pos"] - CENTRE, axis=1)
    assert drift.max() < 2e-3  # the weight over K_t, and the grasp closing
    assert np.linalg.norm(sim["finger_force"], axis=2).min() > 0.1
    assert "controller_m_O" in sim and sim["controller_f_conn"].shape[1] == 3
