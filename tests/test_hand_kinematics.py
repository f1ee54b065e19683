"""Hand kinematics: Karlsruhe against 002's closed form, Jacobians against finite differences."""
from __future__ import annotations

import copy

import numpy as np
import pytest
from omegaconf import OmegaConf

from pipeline.paths import CONF_DIR
from stages.lib.geometry import so3
from stages.lib.hands.kinematics import (finger_fk, hand_fk, morphology_jacobians,
                                     point_jacobian, tip_point)
from stages.lib.hands.morphology import Finger, Hand, random_hand

rng = np.random.default_rng(3)


def load_hand(name: str) -> Hand:
    from stages.lib.hands.reference import load

    return load(OmegaConf.to_container(OmegaConf.load(CONF_DIR / "hand" / f"{name}.yaml")))


def eq_5_3(q: np.ndarray, l1=0.020, l2=0.055, l3=0.054) -> np.ndarray:
    """002 eq. 5.3: the end of link three in the finger's base frame."""
    c1, s1 = np.cos(q[:, 0]), np.sin(q[:, 0])
    c2, s2 = np.cos(q[:, 1]), np.sin(q[:, 1])
    c23, s23 = np.cos(q[:, 1] + q[:, 2]), np.sin(q[:, 1] + q[:, 2])
    reach = l3 * c23 + l2 * c2 + l1
    return np.stack([c1 * reach, s1 * reach, l3 * s23 + l2 * s2], axis=1)


def test_karlsruhe_finger_matches_002_closed_form():
    hand = load_hand("karlsruhe")
    assert hand.nq == 9 and len(hand.fingers) == 3
    q = rng.uniform(-np.pi / 2, np.pi / 2, size=(200, 9))
    tips = hand_fk(hand, q)
    for j, (f, s) in enumerate(zip(hand.fingers, hand.q_slices())):
        want = f.base_pos + eq_5_3(q[:, s]) @ so3.to_matrix(f.base_quat).T
        assert np.abs(tips[:, j] - want).max() < 1e-9
    # the three fingers are one finger turned by 120 degrees about z of the hand frame
    Rz = so3.to_matrix(so3.from_axis_angle(np.array([0, 0, 1.0]), -2 * np.pi / 3))
    same = np.tile(q[:, :3], (1, 3))
    t = hand_fk(hand, same)
    assert np.allclose(t[:, 1], t[:, 0] @ Rz.T, atol=1e-7)


def test_point_jacobian_matches_finite_differences():
    hand = random_hand(rng, 3)
    for f in hand.fingers:
        q = rng.uniform(-1.5, 1.5, size=(5, f.dof))
        offset = rng.normal(size=(5, 3)) * f.tip_radius
        s = finger_fk(f, q)
        J = point_jacobian(s, tip_point(s, offset))
        h = 1e-6
        for i in range(f.dof):
            e = np.zeros(f.dof)
            e[i] = h
            sp, sm = finger_fk(f, q + e), finger_fk(f, q - e)
            fd = (tip_point(sp, offset) - tip_point(sm, offset)) / (2 * h)
            assert np.abs(J[:, :, i] - fd).max() <= 1e-6 * max(np.abs(fd).max(), 1e-3)


def _finger_with(f: Finger, **kw) -> Finger:
    d = dict(name=f.name, base_pos=f.base_pos, base_quat=f.base_quat, axes=f.axes,
             lengths=f.lengths, q_min=f.q_min, q_max=f.q_max, tau_max=f.tau_max)
    d.update(kw)
    return Finger(**d)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_morphology_jacobians_match_finite_differences(seed):
    r = np.random.default_rng(seed)
    f = random_hand(r, 1, dofs=[4]).fingers[0]
    raw = f.axes * r.uniform(0.5, 2.0, size=(4, 1))  # unnormalised axis parameters
    q = r.uniform(-1.5, 1.5, size=(4, 4))
    J = morphology_jacobians(f, q, axes_raw=raw)
    h = 1e-6
    for i in range(4):
        e = np.zeros(4)
        e[i] = h
        fd = (finger_fk(_finger_with(f, lengths=f.lengths + e), q).tip
              - finger_fk(_finger_with(f, lengths=f.lengths - e), q).tip) / (2 * h)
        assert np.allclose(J["lengths"][:, :, i], fd, atol=1e-8)
        for c in range(3):
            d = np.zeros((4, 3))
            d[i, c] = h
            fd = (finger_fk(_finger_with(f, axes=raw + d), q).tip
                  - finger_fk(_finger_with(f, axes=raw - d), q).tip) / (2 * h)
            err = np.abs(J["axes"][:, :, i, c] - fd).max()
            assert err <= 1e-6 * max(np.abs(fd).max(), 1e-3), err
    for c in range(3):
        d = np.zeros(3)
        d[c] = h
        fd = (finger_fk(_finger_with(f, base_pos=f.base_pos + d), q).tip
              - finger_fk(_finger_with(f, base_pos=f.base_pos - d), q).tip) / (2 * h)
        assert np.allclose(J["base_pos"][:, :, c], fd, atol=1e-8)


def dh_product(rows: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The textbook D-H chain T = prod Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i); tip position."""
    T = np.eye(4)
    for (th0, d, a, al), qi in zip(rows, q):
        th = th0 + qi
        ct, st, ca, sa = np.cos(th), np.sin(th), np.cos(al), np.sin(al)
        T = T @ np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st],
                          [0, sa, ca, d], [0, 0, 0, 1]])
    return T[:3, 3]


def test_human_digits_are_003s_dh_chains():
    from stages.lib.hands.reference import human_hand

    cfg = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "hand" / "human.yaml"))
    hand = human_hand(cfg)
    assert [f.name for f in hand.fingers] == ["thumb", "index", "middle", "ring", "small"]
    HL = cfg["hand_length"]
    index = hand.fingers[1]
    seg = np.asarray(cfg["digits"]["index"]["segments"]) * HL
    rows = np.stack([np.radians(cfg["dh"]["theta_offset_deg"]), np.zeros(5),
                     [0, seg[0], 0, seg[1], seg[2] + seg[3]],
                     np.radians(cfg["dh"]["alpha_deg"])], axis=1)
    q = index.q_min + (index.q_max - index.q_min) * rng.uniform(size=(50, 5))
    ours = finger_fk(index, q).tip - index.base_pos
    want = np.stack([dh_product(rows, qk) for qk in q])
    assert np.abs(ours - want).max() < 1e-12
    assert np.allclose(np.degrees(index.q_max), [60, 35, 60, 55, 80])
    # scaling with the hand length
    big = human_hand({**cfg, "hand_length": 2 * HL, "hand_breadth": 2 * cfg["hand_breadth"]})
    assert np.allclose(finger_fk(big.fingers[1], q).tip, 2 * finger_fk(index, q).tip)


def test_dlr_hand_couples_medial_and_distal_joints():
    hand = load_hand("dlr2")
    assert len(hand.fingers) == 4 and hand.nq == 12
    f = hand.fingers[1]
    assert f.joints == 4 and f.dof == 3
    q = rng.uniform(-0.3, 1.0, size=(6, 3))
    ang = f.joint_angles(q)
    assert np.allclose(ang[:, 2], ang[:, 3])
    s = finger_fk(f, q)
    J = point_jacobian(s, s.tip, f)
    h = 1e-6
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        fd = (finger_fk(f, q + e).tip - finger_fk(f, q - e).tip) / (2 * h)
        assert np.allclose(J[:, :, i], fd, atol=1e-8)
    reach = np.linalg.norm(finger_fk(f, np.zeros((1, 3))).tip - f.base_pos)
    assert reach == pytest.approx(0.155)


def test_human_index_reach_envelope(tmp_path):
    from stages.lib.hands.analysis import reach_envelope, save_envelope

    index = load_hand("human").fingers[1]
    env = reach_envelope(index, samples=20000, seed=0)
    assert 1e-5 < env.volume < 4 / 3 * np.pi * index.lengths.sum() ** 3
    save_envelope(env, tmp_path / "index.ply", tmp_path / "index.png", "human index")
    assert (tmp_path / "index.png").stat().st_size > 1000


def test_morphology_jacobians_at_a_point_on_the_fingertip():
    r = np.random.default_rng(11)
    f = random_hand(r, 1, dofs=[3]).fingers[0]
    q = r.uniform(-1.5, 1.5, size=(3, 3))
    u = r.normal(size=(3, 3)) * 0.01
    J = morphology_jacobians(f, q, offset_local=u)
    h = 1e-6
    for i in range(3):
        for c in range(3):
            d = np.zeros((3, 3))
            d[i, c] = h
            fd = (tip_point(finger_fk(_finger_with(f, axes=f.axes + d), q), u)
                  - tip_point(finger_fk(_finger_with(f, axes=f.axes - d), q), u)) / (2 * h)
            assert np.abs(J["axes"][:, :, i, c] - fd).max() <= 1e-6 * max(np.abs(fd).max(), 1e-3)
        e = np.zeros(3)
        e[i] = h
        fd = (tip_point(finger_fk(_finger_with(f, lengths=f.lengths + e), q), u)
              - tip_point(finger_fk(_finger_with(f, lengths=f.lengths - e), q), u)) / (2 * h)
        assert np.allclose(J["lengths"][:, :, i], fd, atol=1e-8)


@pytest.mark.parametrize("k", [1, 3, 5])
def test_tip_jacobian_derivatives_match_finite_differences(k):
    from stages.lib.hands.kinematics import tip_jacobian_derivatives

    r = np.random.default_rng(21)
    f = random_hand(r, 1, dofs=[k]).fingers[0]
    raw = f.axes * r.uniform(0.5, 2.0, size=(k, 1))
    q = r.uniform(-1.5, 1.5, size=(4, k))
    u = r.normal(size=(4, 3)) * 0.01

    def J(ff, qq, uu):
        s = finger_fk(ff, qq)
        return point_jacobian(s, tip_point(s, uu))

    D = tip_jacobian_derivatives(f, q, raw, u)
    h = 1e-6
    scale = np.abs(J(f, q, u)).max()
    for m in range(k):
        e = np.zeros(k)
        e[m] = h
        fd = (J(f, q + e, u) - J(f, q - e, u)) / (2 * h)
        assert np.abs(D["q"][..., m] - fd).max() <= 1e-6 * scale
        fd = (J(_finger_with(f, lengths=f.lengths + e), q, u)
              - J(_finger_with(f, lengths=f.lengths - e), q, u)) / (2 * h)
        assert np.abs(D["l"][..., m] - fd).max() <= 1e-6 * max(scale, 1.0)
        for c in range(3):
            d = np.zeros((k, 3))
            d[m, c] = h
            fd = (J(_finger_with(f, axes=raw + d), q, u)
                  - J(_finger_with(f, axes=raw - d), q, u)) / (2 * h)
            assert np.abs(D["a"][..., m, c] - fd).max() <= 1e-6 * max(scale, 1.0)
            du = np.zeros((4, 3))
            du[:, c] = h
            fd = (J(f, q, u + du) - J(f, q, u - du)) / (2 * h)
            assert np.abs(D["u"][..., c] - fd).max() <= 1e-6 * max(scale, 1.0)


def test_link_point_jacobians_match_finite_differences():
    from stages.lib.hands.kinematics import link_point_jacobians

    r = np.random.default_rng(31)
    f = random_hand(r, 1, dofs=[3]).fingers[0]
    raw = f.axes * r.uniform(0.5, 2.0, size=(3, 1))
    q = r.uniform(-1.5, 1.5, size=(4, 3))
    link, frac = 1, np.full(4, 0.4)
    local = np.array([0.0, 0.003, -0.002])

    def point(ff, qq):
        s = finger_fk(ff, qq)
        return s.o[:, link] + np.einsum("bij,j->bi", s.R[:, link],
                                        local + np.array([frac[0] * ff.lengths[link], 0, 0]))

    D = link_point_jacobians(f, q, raw, link, point(f, q), frac)
    h = 1e-6
    for j in range(3):
        e = np.zeros(3)
        e[j] = h
        assert np.allclose(D["q"][:, :, j], (point(f, q + e) - point(f, q - e)) / (2 * h),
                           atol=1e-8)
        fd = (point(_finger_with(f, lengths=f.lengths + e), q)
              - point(_finger_with(f, lengths=f.lengths - e), q)) / (2 * h)
        assert np.allclose(D["l"][:, :, j], fd, atol=1e-8)
        for c in range(3):
            d = np.zeros((3, 3))
            d[j, c] = h
            fd = (point(_finger_with(f, axes=raw + d), q)
                  - point(_finger_with(f, axes=raw - d), q)) / (2 * h)
            assert np.allclose(D["a"][:, :, j, c], fd, atol=1e-8)


def test_forward_kinematics_follows_a_finger_changed_in_place():
    """The per-finger constants (base rotation, axis cross-product matrices, coupling) are
    cached on the finger; changing its axes, base orientation or coupling afterwards must not
    reuse them."""
    r = np.random.default_rng(8)
    f = random_hand(r, 1, dofs=[3]).fingers[0]
    q = r.uniform(-1.0, 1.0, size=(5, 3))
    before = finger_fk(f, q).tip
    for change in ("axes", "base_quat"):
        if change == "axes":
            f.axes = so3.normalize(r.normal(size=(3, 3)))
        else:
            f.base_quat = so3.normalize(r.normal(size=4))
        fresh = copy.copy(f)
        fresh.__dict__.pop("_fk_constants", None)
        now = finger_fk(f, q)
        assert not np.allclose(now.tip, before)
        for name in ("R", "o", "w", "tip"):
            assert np.array_equal(getattr(now, name), getattr(finger_fk(fresh, q), name))
        before = now.tip
    f.ratio = np.array([1.0, 1.0, 0.5])
    assert not np.array_equal(point_jacobian(finger_fk(f, q), before, f),
                              point_jacobian(finger_fk(f, q), before))


def test_batched_damped_least_squares_is_each_start_on_its_own():
    """Inverse kinematics runs its random restarts as one batch: each start must take the
    steps it would take alone (the same poses, bit for bit), stopping on its own."""
    from stages.lib.hands.analysis import _dls

    r = np.random.default_rng(12)
    f = random_hand(r, 1, dofs=[4]).fingers[0]
    target = finger_fk(f, r.uniform(f.q_min, f.q_max)[None]).tip[0]
    starts = f.q_min + (f.q_max - f.q_min) * r.uniform(size=(6, 4))
    starts[0] = r.uniform(f.q_min, f.q_max)
    q, err = _dls(f, target, starts, 60, 1e-3)
    for i in range(6):
        qi, ei = _dls(f, target, starts[i], 60, 1e-3)
        assert np.array_equal(q[i], qi[0]) and err[i] == ei[0]
    assert err.min() < 1e-6  # some start reaches the reachable target
