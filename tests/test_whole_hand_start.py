"""The whole-hand start (stages.lib.whole_hand_model.solve.frontal_start): a contact span
starts from the designed keyframe pose where its contact is on the tip's front, or close
behind the equator for a finger without redundancy (another pose is another IK branch), and
for a redundant one too in the second start (``keep_branch``); otherwise from the reaching
pose whose contact is nearest the tip's axis."""
from __future__ import annotations

import numpy as np

from stages.lib.geometry import so3
from stages.lib.hands.kinematics import finger_fk
from stages.lib.hands.morphology import Finger
from stages.lib.whole_hand_model.solve import (FRONT_ANGLE_KEEP_DEG, FRONT_ANGLE_START_DEG,
                                     frontal_start)


def finger(joints: int) -> Finger:
    axes = [[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [0.0, -1.0, 0.0], [0.0, -1.0, 0.0]][:joints]
    lengths = [0.02, 0.05, 0.04, 0.03][:joints]
    return Finger("f", base_pos=[0.0, 0.0, 0.0], base_quat=so3.identity(), axes=axes,
                  lengths=lengths, q_min=-2.6, q_max=2.6, tau_max=1.0, link_radius=0.006,
                  tip_radius=0.01)


def contact_at(f: Finger, q: np.ndarray, angle_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """The tip centre at q and the object normal that puts the contact angle_deg from the
    tip's axis (in the plane of the flexion joints)."""
    st = finger_fk(f, q[None])
    a = np.radians(angle_deg)
    d = st.R_tip[0] @ np.array([np.cos(a), 0.0, -np.sin(a)])  # centre to contact
    return st.tip[0], -d


def angle_of(f: Finger, q: np.ndarray, normal: np.ndarray) -> float:
    R = finger_fk(f, q[None]).R_tip[0]
    return float(np.degrees(np.arccos(np.clip(-R[:, 0] @ normal, -1.0, 1.0))))


def test_a_three_joint_finger_keeps_its_branch_close_behind_the_equator():
    f = finger(3)
    q_key = np.array([0.3, 0.6, 1.1])
    between = 0.5 * (90.0 + FRONT_ANGLE_KEEP_DEG)
    assert between > FRONT_ANGLE_START_DEG
    centre, normal = contact_at(f, q_key, between)
    q = frontal_start(f, centre, normal, q_key, np.random.default_rng(0))
    assert np.abs(q - q_key).max() < 1e-6


def test_a_contact_far_behind_the_tip_starts_from_a_frontal_pose():
    f = finger(3)
    q_key = np.array([0.3, 0.6, 1.1])
    centre, normal = contact_at(f, q_key, FRONT_ANGLE_KEEP_DEG + 30.0)
    q = frontal_start(f, centre, normal, q_key, np.random.default_rng(0))
    assert np.linalg.norm(finger_fk(f, q[None]).tip[0] - centre) < 1e-6
    assert angle_of(f, q, normal) < FRONT_ANGLE_KEEP_DEG


def test_a_redundant_finger_turns_its_tip_to_the_contact():
    f = finger(4)
    q_key = np.array([0.3, 0.6, 0.7, 0.5])
    centre, normal = contact_at(f, q_key, 0.5 * (90.0 + FRONT_ANGLE_KEEP_DEG))
    q = frontal_start(f, centre, normal, q_key, np.random.default_rng(0))
    assert np.linalg.norm(finger_fk(f, q[None]).tip[0] - centre) < 1e-6
    assert angle_of(f, q, normal) <= FRONT_ANGLE_START_DEG


def test_the_second_start_keeps_a_redundant_fingers_branch():
    """keep_branch: the designed pose of a four-joint finger is kept close behind the equator
    (the first start turned it onto the contact, above), and a contact far behind the tip
    still starts from a frontal pose."""
    f = finger(4)
    q_key = np.array([0.3, 0.6, 0.7, 0.5])
    centre, normal = contact_at(f, q_key, 0.5 * (90.0 + FRONT_ANGLE_KEEP_DEG))
    q = frontal_start(f, centre, normal, q_key, np.random.default_rng(0), keep_branch=True)
    assert np.abs(q - q_key).max() < 1e-6
    centre, normal = contact_at(f, q_key, FRONT_ANGLE_KEEP_DEG + 30.0)
    q = frontal_start(f, centre, normal, q_key, np.random.default_rng(0), keep_branch=True)
    assert np.linalg.norm(finger_fk(f, q[None]).tip[0] - centre) < 1e-6
    assert angle_of(f, q, normal) < FRONT_ANGLE_KEEP_DEG
