"""URDF and MJCF of reference and random hands load in pinocchio and MuJoCo and reproduce the
fingertip positions of our kinematics."""
from __future__ import annotations

import numpy as np
import pytest

from stages.lib.hands.export import to_mjcf, to_urdf
from stages.lib.hands.kinematics import hand_fk
from stages.lib.hands.morphology import random_hand
from tests.test_hand_kinematics import load_hand

HANDS = [("karlsruhe", None), ("dlr2", None), ("human", None)] + [
    (f"random{s}", s) for s in range(3)]


def joint_angles(hand, Q):
    return np.concatenate([f.joint_angles(Q[:, s]) for f, s in zip(hand.fingers,
                                                                   hand.q_slices())], axis=1)


def make(name, seed):
    return load_hand(name) if seed is None else random_hand(np.random.default_rng(seed), 3)


def random_q(hand, rng, n):
    lo, hi = hand.q_min, hand.q_max
    return lo + (hi - lo) * rng.uniform(size=(n, hand.nq))


@pytest.mark.parametrize("name,seed", HANDS, ids=[h[0] for h in HANDS])
def test_pinocchio_reproduces_fingertips_from_urdf_and_mjcf(tmp_path, name, seed):
    import pinocchio as pin

    hand = make(name, seed)
    urdf, mjcf = tmp_path / "hand.urdf", tmp_path / "hand.xml"
    urdf.write_text(to_urdf(hand))
    mjcf.write_text(to_mjcf(hand))
    rng = np.random.default_rng(7)
    Q = random_q(hand, rng, 20)
    want = hand_fk(hand, Q)
    for model in (pin.buildModelFromUrdf(str(urdf)), pin.buildModelFromMJCF(str(mjcf))):
        data = model.createData()
        idx = [model.joints[model.getJointId(f"{f.name}_j{i}")].idx_q
               for f in hand.fingers for i in range(f.joints)]
        assert model.nq == sum(f.joints for f in hand.fingers)
        angles = joint_angles(hand, Q)
        for k in range(len(Q)):
            q = np.zeros(model.nq)
            q[idx] = angles[k]
            pin.forwardKinematics(model, data, q)
            pin.updateFramePlacements(model, data)
            for j, f in enumerate(hand.fingers):
                if model.existFrame(f"{f.name}_tip"):
                    p = data.oMf[model.getFrameId(f"{f.name}_tip")].translation
                else:  # MJCF: the last link's frame, tip at (l, 0, 0)
                    M = data.oMf[model.getFrameId(f"{f.name}_link{f.joints - 1}")]
                    p = M.act(np.array([f.lengths[-1], 0.0, 0.0]))
                assert np.linalg.norm(p - want[k, j]) < 1e-6


@pytest.mark.parametrize("name,seed", HANDS, ids=[h[0] for h in HANDS])
def test_mujoco_reproduces_fingertips_from_urdf_and_mjcf(tmp_path, name, seed):
    import mujoco

    hand = make(name, seed)
    rng = np.random.default_rng(8)
    Q = random_q(hand, rng, 20)
    want = hand_fk(hand, Q)
    (tmp_path / "hand.urdf").write_text(to_urdf(hand))
    for model in (mujoco.MjModel.from_xml_string(to_mjcf(hand)),
                  mujoco.MjModel.from_xml_path(str(tmp_path / "hand.urdf"))):
        data = mujoco.MjData(model)
        adr = [model.joint(f"{f.name}_j{i}").qposadr[0] for f in hand.fingers
               for i in range(f.joints)]
        angles = joint_angles(hand, Q)
        for k in range(len(Q)):
            data.qpos[:] = 0
            data.qpos[adr] = angles[k]
            mujoco.mj_kinematics(model, data)
            for j, f in enumerate(hand.fingers):
                body = data.body(f"{f.name}_link{f.joints - 1}")
                p = body.xpos + body.xmat.reshape(3, 3) @ np.array([f.lengths[-1], 0, 0])
                assert np.linalg.norm(p - want[k, j]) < 1e-6


@pytest.mark.parametrize("name,seed", HANDS, ids=[h[0] for h in HANDS])
def test_mjcf_and_urdf_joint_ranges_are_the_hands_in_radians(name, seed):
    import mujoco
    import pinocchio as pin

    hand = make(name, seed)
    lo = np.concatenate([f.joint_angles(f.q_min) for f in hand.fingers])
    hi = np.concatenate([f.joint_angles(f.q_max) for f in hand.fingers])
    want = np.c_[np.minimum(lo, hi), np.maximum(lo, hi)]
    m = mujoco.MjModel.from_xml_string(to_mjcf(hand))
    names = [f"{f.name}_j{i}" for f in hand.fingers for i in range(f.joints)]
    got = np.array([m.jnt_range[m.joint(n).id] for n in names])
    assert np.allclose(got, want, atol=1e-9)
    model = pin.buildModelFromXML(to_urdf(hand))
    idx = [model.joints[model.getJointId(n)].idx_q for n in names]
    assert np.allclose(np.c_[model.lowerPositionLimit[idx], model.upperPositionLimit[idx]],
                       want, atol=1e-9)


@pytest.mark.parametrize("name,seed", HANDS, ids=[h[0] for h in HANDS])
def test_mjcf_has_a_torque_actuator_per_coordinate_within_tau_max(name, seed):
    import mujoco

    hand = make(name, seed)
    m = mujoco.MjModel.from_xml_string(to_mjcf(hand))
    assert m.nu == hand.nq
    tau = np.concatenate([f.tau_max for f in hand.fingers])
    assert np.all(m.actuator_ctrllimited == 1)
    assert np.allclose(m.actuator_ctrlrange, np.c_[-tau, tau])
    for u, (f, d) in enumerate((f, d) for f in hand.fingers for d in range(f.dof)):
        lead = int(np.flatnonzero(f.source == d)[0])
        assert m.actuator(u).name == f"{f.name}_q{d}"
        assert m.actuator_trntype[u] == mujoco.mjtTrn.mjTRN_JOINT
        assert m.joint(m.actuator_trnid[u, 0]).name == f"{f.name}_j{lead}"
        # the coordinate's torque at its leader joint, whose angle is ratio * q_d
        assert m.actuator_gear[u, 0] == pytest.approx(1.0 / f.ratio[lead])


@pytest.mark.parametrize("name,seed", HANDS, ids=[h[0] for h in HANDS])
def test_urdf_effort_and_velocity_are_each_joints_torque_and_speed_limits(name, seed):
    import xml.etree.ElementTree as ET

    hand = make(name, seed)
    limits = {j.get("name"): j.find("limit") for j in
              ET.fromstring(to_urdf(hand)).iter("joint") if j.get("type") == "revolute"}
    for f in hand.fingers:
        for i in range(f.joints):
            lim = limits[f"{f.name}_j{i}"]
            d, r = f.source[i], abs(f.ratio[i])
            assert float(lim.get("effort")) == pytest.approx(f.tau_max[d])
            assert float(lim.get("velocity")) == pytest.approx(f.v_max[d] * r)


def test_exported_limits_follow_the_hand_not_a_placeholder():
    from stages.lib.hands.morphology import Hand

    cfg = {"name": "two", "fingers": [
        {"base_pos": [0, 0, 0], "axes": [[0, 0, 1], [0, 1, 0], [0, 1, 0]],
         "lengths": [0.0, 0.05, 0.03], "source": [0, 1, 1], "ratio": [1.0, 1.0, 2.0],
         "tau_max": [0.7, 1.3], "v_max": [3.0, 4.5], "q_min": [-0.5, -1.0],
         "q_max": [0.5, 0.25]}]}
    import mujoco

    hand = Hand.from_dict(cfg)
    m = mujoco.MjModel.from_xml_string(to_mjcf(hand))
    assert m.nu == 2 and np.allclose(m.actuator_ctrlrange, [[-0.7, 0.7], [-1.3, 1.3]])
    assert np.allclose(m.actuator_gear[:, 0], [1.0, 1.0])
    assert np.allclose([m.jnt_range[m.joint(f"finger0_j{i}").id] for i in range(3)],
                       [[-0.5, 0.5], [-1.0, 0.25], [-2.0, 0.5]])
    urdf = to_urdf(hand)
    assert 'effort="1.3" velocity="9"' in urdf and 'effort="0.7" velocity="3"' in urdf
