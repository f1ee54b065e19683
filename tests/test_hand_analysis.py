"""IK reaches reachable targets and names unreachable ones; torques by virtual work;
reach envelopes."""
from __future__ import annotations

import numpy as np
import pytest

from stages.lib.hands.analysis import inverse_kinematics, joint_torques, reach_envelope, save_envelope
from stages.lib.hands.kinematics import finger_fk, tip_point
from stages.lib.hands.morphology import random_hand
from tests.test_hand_kinematics import load_hand


def test_ik_reaches_reachable_targets_within_a_tenth_of_a_millimetre():
    hand = load_hand("karlsruhe")
    f = hand.fingers[0]
    rng = np.random.default_rng(0)
    for _ in range(10):
        q_true = f.q_min + (f.q_max - f.q_min) * rng.uniform(0.1, 0.9, size=f.dof)
        target = finger_fk(f, q_true[None]).tip[0]
        res = inverse_kinematics(f, target, q_nominal=np.zeros(f.dof))
        assert res.reachable and res.distance <= 1e-4
        assert np.all(res.q >= f.q_min - 1e-12) and np.all(res.q <= f.q_max + 1e-12)
        assert np.linalg.norm(finger_fk(f, res.q[None]).tip[0] - target) <= 1e-4


def test_ik_prefers_the_nominal_posture_when_redundant():
    f = random_hand(np.random.default_rng(4), 1, dofs=[4]).fingers[0]
    q_nom = np.array([0.3, -0.2, 0.4, 0.1])
    target = finger_fk(f, np.array([[0.35, -0.1, 0.5, 0.2]])).tip[0]
    res = inverse_kinematics(f, target, q_nominal=q_nom)
    assert res.reachable
    # no worse than the posture that generated the target
    assert res.objective <= np.sum(np.abs(np.array([0.35, -0.1, 0.5, 0.2]) - q_nom)) + 1e-6


def test_ik_names_unreachable_targets_with_the_distance_left():
    f = load_hand("karlsruhe").fingers[0]
    far = f.base_pos + np.array([0.0, 0.0, -0.5])  # 0.5 m below the base: beyond 129 mm
    res = inverse_kinematics(f, far)
    assert not res.reachable
    reach = f.lengths.sum()
    assert res.distance == pytest.approx(0.5 - reach, abs=2e-3)


def test_torques_agree_with_virtual_work():
    hand = load_hand("karlsruhe")
    rng = np.random.default_rng(1)
    q = rng.uniform(-1.2, 1.2, size=(4, hand.nq))
    F = rng.normal(size=(4, 3, 3))
    offsets = rng.normal(size=(4, 3, 3)) * 0.005
    tau = joint_torques(hand, q, F, offsets)
    h = 1e-6

    def tips(qq):
        return np.stack([tip_point(finger_fk(f, qq[:, s]), offsets[:, j])
                         for j, (f, s) in enumerate(zip(hand.fingers, hand.q_slices()))], 1)

    for i in range(hand.nq):
        e = np.zeros(hand.nq)
        e[i] = h
        work = np.einsum("bja,bja->b", (tips(q + e) - tips(q - e)) / (2 * h), F)
        assert np.allclose(tau[:, i], work, atol=1e-8)


def test_reach_envelope_volume_and_files(tmp_path):
    f = load_hand("karlsruhe").fingers[0]
    env = reach_envelope(f, samples=5000, seed=0)
    reach = f.lengths.sum()
    assert 0 < env.volume < 4 / 3 * np.pi * reach**3
    assert np.linalg.norm(env.points - f.base_pos, axis=1).max() <= reach + 1e-12
    save_envelope(env, tmp_path / "env.ply", tmp_path / "env.png", "karlsruhe finger1")
    import open3d as o3d

    assert len(o3d.io.read_point_cloud(str(tmp_path / "env.ply")).points) == 5000
    assert (tmp_path / "env.png").stat().st_size > 1000
