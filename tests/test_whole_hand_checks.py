"""The whole-hand stage refuses plans a hand could not execute: a joint that jumps, a link
that passes through the object between two frames, a contact behind the fingertip's
equator. Each plan is built so that it fails that one check and would pass the frames-only
checks of before; the stage's own checks (stages.lib.whole_hand_model.checks) must name it."""
from __future__ import annotations

import numpy as np

from stages.lib.floating_model.problem import FloatingModel
from stages.lib.geometry import so3
from stages.lib.geometry.shapes import Sphere
from stages.lib.hands.morphology import Finger, Hand
from stages.lib.whole_hand_model.checks import (contact_modes, joint_rates,
                                                subframe_penetration, verdict)
from stages.lib.whole_hand_model.problem import WholeHandModel, WholeHandState
from stages.lib.whole_hand_model.solve import fixed_bodies

DT = 0.1


def one_finger(joints: int = 1) -> Hand:
    """A finger on the palm pointing along +x, turning about +z: its single link sweeps the
    plane z = 0 (tip radius 8 mm, link radius 6 mm, link 60 mm)."""
    f = Finger("f", base_pos=[0.0, 0.0, 0.02], base_quat=so3.identity(),
               axes=[[0.0, 0.0, 1.0]] * joints, lengths=[0.06 / joints] * joints,
               q_min=-3.0, q_max=3.0, tau_max=1.0, link_radius=0.006, tip_radius=0.008)
    return Hand("one", [f])


def plan(q: np.ndarray, object_pos: np.ndarray, u: np.ndarray, radius: float = 0.01,
         active: bool = True) -> WholeHandState:
    """A whole-hand state with the object (a sphere) still at ``object_pos`` and one hand
    contact made by the finger with offset ``u`` at every frame."""
    T = len(q)
    shape = Sphere(radius)
    fm = FloatingModel(
        shape=shape, mass=0.1, inertia=np.eye(3) * 1e-5, gravity=np.zeros(3), dt=DT,
        q_ref=np.tile(so3.identity(), (T, 1)), n_hand=1, n_env=0, mu=np.array([0.8]),
        table_height=0.0, goal_frames=np.array([T - 1]), goal_pos=object_pos[None],
        goal_quat=so3.identity()[None], rot_scale=0.05, ce_frames=np.zeros(0, int),
        ce_point=np.zeros(3), ce_target=np.zeros((0, 3)), alpha=3.0, eta=1e-3, eps_f=1e-2,
        force_scale=1.0)
    c = np.full((T, 1), 1.0 if active else 0.0)
    xf = fm.layout.join(np.tile(object_pos, (T, 1)), np.zeros((T, 3)), np.zeros((T, 1, 3)),
                        np.tile([[radius, 0.0, 0.0]], (T, 1, 1)), c)
    hand = one_finger(q.shape[1])
    model = WholeHandModel(fm, hand, np.eye(3), np.zeros(3), np.array([0]), c,
                           obstacles=fixed_bodies(np.eye(3), np.zeros(3), None))
    return WholeHandState(model, model.join(xf, q, np.tile(u, (T, 1, 1))))


def passing() -> tuple[dict, dict, dict, dict, dict]:
    """Figures of a plan that holds every bar, to vary one at a time."""
    valid = {"valid": True}
    hc = {"tip_contact_distance_max": 0.0, "joint_limit_violation": 0.0,
          "torque_ratio_max": 0.1, "finger_friction_ratio_max": 0.5}
    rates = {"joint_step_max_deg": 5.0, "joint_step_frame": 1, "joint_speed_ratio_max": 0.2,
             "joint_speed_frame": 1, "joint_accel_ratio_max": 0.1, "joint_accel_frame": 1}
    pen = {"penetration_max": -1e-3, "penetration_at": 0.0, "penetration_with": "object"}
    modes = {"tip_angle_max_deg": 10.0, "tip_angle_excess_deg": -80.0, "tip_angle_frame": 0,
             "finger_slides": 0,
             "finger_slides_kinetic": 0}
    return valid, hc, rates, pen, modes


def test_the_passing_figures_pass():
    assert verdict(*passing(), []) == (True, "")


def test_a_joint_that_jumps_90_degrees_is_refused():
    q = np.array([[0.0], [0.0], [np.pi / 2], [np.pi / 2]])
    s = plan(q, np.array([0.0, 0.2, 0.02]), np.array([0.008, 0.0, 0.0]), active=False)
    rates = joint_rates(s)
    assert abs(rates["joint_step_max_deg"] - 90.0) < 1e-9 and rates["joint_step_frame"] == 2
    assert rates["joint_speed_ratio_max"] > 1.0  # 15.7 rad/s against 6
    valid, hc, _, pen, modes = passing()
    ok, why = verdict(valid, hc, rates, pen, modes, [])
    assert not ok and "joint speed" in why and "frame 2" in why and "90.0 deg" in why
    # the same turn spread over many frames is within the limits
    slow = plan(np.linspace(0.0, np.pi / 2, 12)[:, None], np.array([0.0, 0.2, 0.02]),
                np.array([0.008, 0.0, 0.0]), active=False)
    assert verdict(valid, hc, joint_rates(slow), pen, modes, [])[0]


def test_a_link_through_the_object_between_two_frames_is_refused():
    # the link swings from -50 to +50 degrees about z in one step; the object sits on its
    # path at 30 mm along x, so the link is clear of it at both frames and through it between
    q = np.radians([[-50.0], [50.0]])
    s = plan(q, np.array([0.03, 0.0, 0.02]), np.array([0.008, 0.0, 0.0]), active=False)
    at_frames = subframe_penetration(s, samples=0)
    assert at_frames["penetration_max"] < 0.0  # the frames alone see nothing
    between = subframe_penetration(s)
    assert between["penetration_max"] > 0.01  # 10 mm sphere + 6 mm link: 16 mm deep midway
    assert 0.0 < between["penetration_at"] < 1.0 and between["penetration_with"] == "object"
    valid, hc, rates, _, modes = passing()
    ok, why = verdict(valid, hc, rates, between, modes, [])
    assert not ok and "penetration" in why and "object" in why


def test_a_contact_behind_the_tips_equator_is_refused():
    q = np.zeros((3, 1))
    r = 0.008
    behind = np.array([-np.sin(np.radians(20.0)), np.cos(np.radians(20.0)), 0.0]) * r
    s = plan(q, np.array([0.06, 0.018, 0.02]), behind)
    modes = contact_modes(s)
    assert abs(modes["tip_angle_max_deg"] - 110.0) < 1e-6
    valid, hc, rates, pen, _ = passing()
    ok, why = verdict(valid, hc, rates, pen, modes, [])
    assert not ok and "behind the front hemisphere" in why
    front = contact_modes(plan(q, np.array([0.06, 0.018, 0.02]),
                               np.array([np.sin(np.radians(20.0)), np.cos(np.radians(20.0)),
                                         0.0]) * r))
    assert abs(front["tip_angle_max_deg"] - 70.0) < 1e-6
    assert verdict(valid, hc, rates, pen, {**modes, **front}, [])[0]


def test_a_sliding_fingertip_needs_kinetic_friction():
    # the object slides 5 mm per step under a still fingertip while its force sits inside
    # the cone: sliding, not rolling, and not Coulomb-consistent
    T = 3
    q = np.zeros((T, 1))
    s = plan(q, np.array([0.078, 0.0, 0.02]), np.array([0.008, 0.0, 0.0]))
    m = s.model
    L = m.floating.layout
    x = np.concatenate([m.floating.layout.join(
        np.array([[0.078, 0.0, 0.02], [0.078, 0.005, 0.02], [0.078, 0.01, 0.02]]),
        np.zeros((T, 3)), np.tile([[[1.0, 0.0, 0.0]]], (T, 1, 1)),
        np.tile([[[-0.01, 0.0, 0.0]]], (T, 1, 1)), np.ones((T, 1))),
        s.q.ravel(), s.u.ravel()])
    assert L.n == m.n_floating
    modes = contact_modes(WholeHandState(m, x))
    assert modes["finger_slides"] == 2 and modes["finger_slides_kinetic"] == 0
    assert abs(modes["sliding_per_contact"][0] - 0.01) < 1e-9
    valid, hc, rates, pen, _ = passing()
    ok, why = verdict(valid, hc, rates, pen, modes, [])
    assert not ok and "2 sliding steps without kinetic friction" in why
