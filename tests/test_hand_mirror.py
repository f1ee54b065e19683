"""The left hand is the right hand's mirror image: at the same coordinates every link frame of
the left hand is the reflection of the right's (checked with our kinematics and, from the
exported URDFs, with pinocchio's), flexion positive on both."""
from __future__ import annotations

import numpy as np
import pytest
from omegaconf import OmegaConf

from pipeline.paths import CONF_DIR
from stages.lib.hands.kinematics import finger_fk, point_jacobian
from stages.lib.hands.mirror import LOCAL, mirror_hand, reflection
from stages.lib.hands.morphology import random_hand
from stages.lib.hands.reference import human_hand

#: the palm's yz plane: the digits spread along x
M = np.diag([-1.0, 1.0, 1.0])


def _human(side: str):
    cfg = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "hand" / "human.yaml"))
    return human_hand({**cfg, "side": side})


def _postures(hand, rng, n=200):
    return hand.q_min + (hand.q_max - hand.q_min) * rng.uniform(size=(n, hand.nq))


def test_the_left_hands_frames_are_the_right_hands_reflected():
    right, left = _human("right"), _human("left")
    assert left.name == "human_left" and right.name == "human"
    rng = np.random.default_rng(11)
    Q = _postures(right, rng)
    for fr, fl, s in zip(right.fingers, left.fingers, right.q_slices()):
        assert np.array_equal(fr.q_min, fl.q_min) and np.array_equal(fr.q_max, fl.q_max)
        a, b = finger_fk(fr, Q[:, s]), finger_fk(fl, Q[:, s])
        assert np.abs(b.tip - a.tip @ M.T).max() < 1e-9
        assert np.abs(b.o - a.o @ M.T).max() < 1e-9
        assert np.abs(b.R - M @ a.R @ LOCAL).max() < 1e-9
        # proper frames, and the tip's hemisphere faces the reflected way
        assert np.allclose(np.linalg.det(b.R), 1.0)
        assert np.abs(b.R_tip[:, :, 0] - a.R_tip[:, :, 0] @ M.T).max() < 1e-9
    # the thumb is on the other side of the palm
    assert right.fingers[0].base_pos[0] < 0 < left.fingers[0].base_pos[0]


def test_flexion_is_positive_on_both_hands():
    """The same increase of a flexion coordinate moves the tips mirror-wise (the Jacobians are
    reflections of each other), not the opposite way."""
    right, left = _human("right"), _human("left")
    rng = np.random.default_rng(5)
    Q = _postures(right, rng, 30)
    for fr, fl, s in zip(right.fingers, left.fingers, right.q_slices()):
        a, b = finger_fk(fr, Q[:, s]), finger_fk(fl, Q[:, s])
        Ja, Jb = point_jacobian(a, a.tip, fr), point_jacobian(b, b.tip, fl)
        assert np.abs(Jb - M @ Ja).max() < 1e-9


@pytest.mark.parametrize("seed", range(3))
def test_a_mirror_through_any_plane_reflects_every_point_and_twice_is_the_hand(seed):
    rng = np.random.default_rng(seed)
    hand = random_hand(rng, 3)
    n = rng.normal(size=3)
    R = reflection(n)
    assert np.allclose(R @ R, np.eye(3)) and np.isclose(np.linalg.det(R), -1.0)
    mirrored = mirror_hand(hand, n)
    back = mirror_hand(mirrored, n)
    Q = _postures(hand, rng, 50)
    for f, g, h, s in zip(hand.fingers, mirrored.fingers, back.fingers, hand.q_slices()):
        a, b, c = finger_fk(f, Q[:, s]), finger_fk(g, Q[:, s]), finger_fk(h, Q[:, s])
        assert np.abs(b.tip - a.tip @ R.T).max() < 1e-9
        assert np.abs(c.tip - a.tip).max() < 1e-9
        assert np.abs(c.R - a.R).max() < 1e-9


def test_pinocchio_finds_the_exported_left_hand_the_mirror_of_the_right(tmp_path):
    """From the URDF files alone: every link frame of the left hand's URDF at random postures
    is M p, M R F of the right hand's."""
    import pinocchio as pin

    from stages.lib.hands.export import to_urdf

    right, left = _human("right"), _human("left")
    models = []
    for hand in (right, left):
        path = tmp_path / f"{hand.name}.urdf"
        path.write_text(to_urdf(hand))
        model = pin.buildModelFromUrdf(str(path))
        models.append((model, model.createData()))
    rng = np.random.default_rng(2)
    Q = _postures(right, rng, 20)
    links = [f"{f.name}_link{i}" for f in right.fingers for i in range(f.joints)]
    names = [f"{f.name}_j{i}" for f in right.fingers for i in range(f.joints)]
    for q in Q:
        frames = []
        for model, data in models:
            qp = pin.neutral(model)
            for name, v in zip(names, q):  # no couplings in the human hand
                qp[model.joints[model.getJointId(name)].idx_q] = v
            pin.forwardKinematics(model, data, qp)
            pin.updateFramePlacements(model, data)
            frames.append([data.oMf[model.getFrameId(n)] for n in links])
        for a, b in zip(*frames):
            assert np.abs(b.translation - M @ a.translation).max() < 1e-9
            assert np.abs(b.rotation - M @ a.rotation @ LOCAL).max() < 1e-9
