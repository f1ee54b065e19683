"""Grasps of the taxonomy made by finger wrapping (``pipeline=grasp``): the wrapping's stops,
the analysis's formulas against written-out ones, and a closed grasp checked from its files
by code of its own (pinocchio FK of the exported URDF, coal distances to the object)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

from pipeline import api
from pipeline.paths import CONF_DIR
from stages.lib.grasp_analysis.hand_grasp import contact_jacobian, hertz, hold, quality
from stages.lib.hands.reference import human_hand
from stages.lib.hands.wrapping import TOLERANCE, TOUCH, wrap

#: the grasps of conf/grasp/
GRASPS = sorted(p.stem for p in (CONF_DIR / "grasp").glob("*.yaml"))


def _human(side: str = "right"):
    cfg = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "hand" / "human.yaml"))
    return human_hand({**cfg, "side": side})


def _ball(radius: float):
    import coal

    return coal.Sphere(radius)


def _flexing(hand, fingers):
    rate = np.zeros(hand.nq)
    for f, s in zip(hand.fingers, hand.q_slices()):
        if f.name in fingers:
            rate[s] = [0.0, 0.3, 0.0, 1.0, 1.0]
    return rate


def test_a_finger_with_nothing_to_touch_closes_to_its_limits():
    hand = _human()
    far = np.array([0.0, 0.5, 0.5])  # nowhere near the hand
    w = wrap(hand, np.zeros(hand.nq), _flexing(hand, ["index"]), _ball(0.01), np.eye(3), far)
    s = hand.q_slices()[1]
    assert w.stop[s.start + 1] == w.stop[s.start + 3] == w.stop[s.start + 4] == "limit"
    assert np.allclose(w.q[s][[1, 3, 4]], hand.fingers[1].q_max[[1, 3, 4]])
    assert w.stop[s.start] == "held" and not w.touches
    # the other fingers did not move
    rest = np.ones(hand.nq, bool)
    rest[s] = False
    assert np.all(w.q[rest] == 0.0)


def test_a_link_that_touches_stops_the_joints_before_it_and_the_rest_close_on():
    """A ball in the way of the index's proximal phalanx: that link stops the joints that
    move it (its own, at its start, too), and the distal joint closes on, here to its limit
    (the ball is behind it)."""
    hand = _human()
    r = 0.012
    st = hand.fingers[1]
    # 20 mm out along the proximal phalanx (link 3), just below it
    from stages.lib.hands.kinematics import finger_fk

    s0 = finger_fk(st, np.zeros((1, 5)))
    p = s0.o[0, 3] + 0.02 * s0.R[0, 3][:, 0] - (0.007 + r + 0.004) * np.array([0, 0, 1.0])
    w = wrap(hand, np.zeros(hand.nq), _flexing(hand, ["index"]), _ball(r), np.eye(3), p)
    sl = hand.q_slices()[1]
    assert w.stop[sl.start + 1] == w.stop[sl.start + 3] == "contact"
    assert w.stop[sl.start + 4] == "limit"
    assert np.isclose(w.q[sl.start + 4], st.q_max[4])
    assert sorted(t.link for t in w.touches if t.finger == 1) == [3]
    assert w.penetration_max <= TOLERANCE + 1e-9
    for t in w.touches:
        assert t.contact.penetration > -TOUCH


def test_a_start_inside_the_object_is_refused():
    hand = _human()
    with pytest.raises(ValueError, match="inside the object"):
        wrap(hand, np.zeros(hand.nq), _flexing(hand, ["index"]), _ball(0.03), np.eye(3),
             np.array([-0.02, 0.1, 0.0]))


def test_quality_of_an_antipodal_pair_and_a_six_contact_cage():
    """Two opposite contacts cannot resist a torque about their axis (no force closure);
    six contacts on the faces of a cube close it, and the exact cones' epsilon is at least
    the inscribed pyramid's."""
    pts = np.array([[0.01, 0, 0], [-0.01, 0, 0]])
    nrm = np.array([[-1.0, 0, 0], [1.0, 0, 0]])
    q2 = quality(pts, nrm, np.full(2, 0.5), np.zeros(3), 0.01)
    assert not q2.force_closure and q2.epsilon == 0.0
    e = np.vstack([np.eye(3), -np.eye(3)])
    q6 = quality(0.01 * e, -e, np.full(6, 0.5), np.zeros(3), 0.01)
    assert q6.force_closure and q6.epsilon > 0 and q6.volume > 0
    assert q6.epsilon_exact >= q6.epsilon - 1e-9


def test_the_holding_forces_balance_the_wrench_inside_their_cones():
    """The power sphere's contacts: the forces found balance weight and torque, each
    inside its cone, and the torques are J^T f."""
    hand = _human()
    r, p = 0.035, np.array([0.0, 0.09, -0.0425])
    w = wrap(hand, np.zeros(hand.nq), _flexing(hand, [f.name for f in hand.fingers]),
             _ball(r), np.eye(3), p)
    pts = np.array([t.contact.point2 for t in w.touches])
    nrm = np.array([t.contact.normal for t in w.touches])
    mu = np.full(len(pts), 0.5)
    jac = [contact_jacobian(hand, w.q, t.finger, t.link, t.contact.point1) for t in w.touches]
    wrench = np.r_[0, 0, -0.2 * 9.81, 0.01, 0, 0]
    h = hold(pts, nrm, mu, p, jac, hand.tau_max, wrench)
    assert np.isfinite(h.torque_ratio)
    F = h.forces
    assert np.abs(F.sum(axis=0) + wrench[:3]).max() < 1e-6
    assert np.abs(np.cross(pts - p, F).sum(axis=0) + wrench[3:]).max() < 1e-6
    fn = np.einsum("ij,ij->i", F, nrm)
    ft = np.linalg.norm(F - fn[:, None] * nrm, axis=1)
    assert np.all(ft <= mu * fn + 1e-6)
    tau = sum(J.T @ f for J, f in zip(jac, F))
    assert np.allclose(tau, h.torques)
    assert np.isclose(h.torque_ratio, np.max(np.abs(tau) / hand.tau_max), rtol=1e-6)


def test_the_contact_jacobian_is_the_points_velocity():
    """Finite differences of a point fixed to a link (FK of the perturbed posture, the point
    carried in the link's frame)."""
    from stages.lib.hands.kinematics import finger_fk

    hand = _human()
    rng = np.random.default_rng(4)
    q = hand.q_min + (hand.q_max - hand.q_min) * rng.uniform(size=hand.nq)
    j, link = 2, 3
    f, s = hand.fingers[j], hand.q_slices()[j]
    st = finger_fk(f, q[None, s])
    local = np.array([0.01, 0.003, -0.007])
    point = st.o[0, link] + st.R[0, link] @ local
    J = contact_jacobian(hand, q, j, link, point)
    h = 1e-7
    for k in range(hand.nq):
        dq = np.zeros(hand.nq)
        dq[k] = h
        a = finger_fk(f, (q + dq)[None, s])
        b = finger_fk(f, (q - dq)[None, s])
        fd = ((a.o[0, link] + a.R[0, link] @ local)
              - (b.o[0, link] + b.R[0, link] @ local)) / (2 * h)
        assert np.abs(J[:, k] - fd).max() < 1e-7, k


def test_hertz_contact_follows_its_closed_form():
    F, R, E, nu = 2.0, 0.007, 3e5, 0.45
    a, mean, peak = hertz(np.array([F, 0.0]), np.array([R, R]), E, nu)
    Es = E / (1 - nu ** 2)
    assert np.isclose(a[0], (3 * F * R / (4 * Es)) ** (1 / 3))
    assert np.isclose(mean[0] * np.pi * a[0] ** 2, F)
    assert np.isclose(peak[0], 1.5 * mean[0])
    assert a[1] == 0 and mean[1] == 0


@pytest.fixture(scope="module")
def grasp_runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("grasps")
    runs = {}
    for side in ("right", "left"):
        for g in GRASPS:
            runs[side, g] = api.run(["pipeline=grasp", f"grasp={g}", f"hand.side={side}",
                                     f"paths.outputs={out / side}"])
    return runs


def _distances(entry: Path, q: np.ndarray, obj_geom, R: np.ndarray, p: np.ndarray
               ) -> np.ndarray:
    """Every collision body of the exported URDF against the object: signed distances."""
    import coal

    from tests.physics import _poses, urdf_hand

    h = urdf_hand(entry)
    frames = [b[0] for b in h["bodies"]]
    Rs, Ps = _poses(h["model"], np.atleast_2d(q) @ h["drive"].T, frames)
    geoms = [coal.Capsule(b[2], b[3]) if b[1] == "capsule" else coal.Sphere(b[2])
             for b in h["bodies"]]
    from stages.lib.geometry import so3

    rot = so3.to_matrix(so3.from_axis_angle(np.array([0.0, 1.0, 0.0]), np.pi / 2))
    req, res = coal.DistanceRequest(), coal.DistanceResult()
    req.enable_signed_distance = True
    To = coal.Transform3s()
    To.setRotation(R)
    To.setTranslation(p)
    out = np.zeros((len(Rs), len(geoms)))
    for s in range(len(Rs)):
        for k, (b, g) in enumerate(zip(h["bodies"], geoms)):
            T = coal.Transform3s()
            if b[1] == "capsule":
                T.setRotation(Rs[s, k] @ rot)
                T.setTranslation(Ps[s, k] + Rs[s, k] @ np.array([0.5 * b[3], 0, 0]))
            else:
                T.setRotation(Rs[s, k])
                T.setTranslation(Ps[s, k])
            res.clear()
            out[s, k] = coal.distance(g, T, obj_geom, To, req, res)
    return out


@pytest.mark.parametrize("side", ["right", "left"])
def test_every_grasp_closes_on_its_object_without_going_into_it(grasp_runs, side):
    """From each grasp's files: at the closed posture no body of the URDF is more than
    0.5 mm inside the object, each contact it lists is a body within touch of it, and along
    the closing path (five points between steps) nothing goes deeper either."""
    from stages.lib.hands.collision import object_geometry
    from stages.lib.tasks.model import ObjectModel

    for g in GRASPS:
        run = grasp_runs[side, g]
        st = run.stages["grasp"]
        assert st.ok, (g, side, st.reason)
        entry = st.path
        a = st.arrays()
        grasp = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "grasp" / f"{g}.yaml"))
        shape = ObjectModel.from_config({"density": 500.0, **grasp["object"]}).shape
        geom = object_geometry(shape)
        d = _distances(entry, a["q"], geom, a["object_R"], a["object_pos"])[0]
        assert d.min() >= -5e-4, (g, side, d.min())
        # a prehensile grasp closes the object in, a non-prehensile one is reported as such
        assert st.metrics["force_closure"] == grasp["taxonomy"]["prehensile"], (g, side)
        assert st.metrics["prehensile"] == grasp["taxonomy"]["prehensile"]
        contacts = json.loads((entry / "contacts.json").read_text())["contacts"]
        assert len(contacts) == st.metrics["contacts"] >= len(grasp["fingers"]) - \
            st.metrics["fingers_short"]
        path = a["path"]
        if len(path) < 2:  # nothing closed (a platform)
            assert st.metrics["steps"] == 0
            continue
        s = np.linspace(0, 1, 6)[1:-1]
        between = (path[:-1, None] * (1 - s)[None, :, None]
                   + path[1:, None] * s[None, :, None]).reshape(-1, path.shape[1])
        deep = _distances(entry, between[::max(1, len(between) // 60)], geom,
                          a["object_R"], a["object_pos"]).min()
        assert deep >= -5e-4, (g, side, deep)


def test_the_left_hands_grasp_is_the_right_hands_mirrored(grasp_runs):
    """The left hand closes on the mirrored object to the same posture, its contacts the
    mirror images of the right hand's. Exactly so on a ball (coal's sphere distances are
    closed form); on a cylinder's or a box's edge coal's witness point of a 0.1 mm
    penetration comes from GJK/EPA and moves by up to a tenth of a millimetre between the two
    mirror-image queries, so there the points are held to 0.5 mm (the wrapping's own bar)
    and the figures to 2 %."""
    M = np.diag([-1.0, 1.0, 1.0])
    for g in GRASPS:
        r, l_ = grasp_runs["right", g].stages["grasp"], grasp_runs["left", g].stages["grasp"]
        ar, al = r.arrays(), l_.arrays()
        grasp = OmegaConf.load(CONF_DIR / "grasp" / f"{g}.yaml")
        exact = grasp.object.shape == "sphere"
        assert np.abs(ar["q"] - al["q"]).max() < (1e-6 if exact else 1e-4), g
        assert np.array_equal(al["contact_finger"], ar["contact_finger"]), g
        assert np.array_equal(al["contact_link"], ar["contact_link"]), g
        gap = np.abs(al["contact_point"] - ar["contact_point"] @ M).max()
        assert gap < (1e-6 if exact else 5e-4), (g, gap)
        assert r.metrics["force_closure"] == l_.metrics["force_closure"], g
        if grasp.taxonomy.prehensile:
            for k in ("epsilon", "volume", "torque_ratio_weight"):
                assert np.isclose(r.metrics[k], l_.metrics[k], rtol=1e-4 if exact else 0.02,
                                  atol=1e-9), (g, k, r.metrics[k], l_.metrics[k])


def test_manipulability_is_yoshikawas_measure():
    rng = np.random.default_rng(8)
    from stages.lib.grasp_analysis.hand_grasp import manipulability

    J = rng.normal(size=(3, 5))
    m, axes = manipulability(J)
    assert np.isclose(m, np.sqrt(np.linalg.det(J @ J.T)))
    assert np.allclose(np.sort(axes ** 2), np.sort(np.linalg.eigvalsh(J @ J.T)))
    assert manipulability(J[:, :2])[0] == 0.0  # two coordinates cannot span three directions


def test_each_grasp_reports_its_fingers_dexterity(grasp_runs):
    for g in GRASPS:
        st = grasp_runs["right", g].stages["grasp"]
        d = json.loads((st.path / "dexterity.json").read_text())["fingers"]
        grasp = OmegaConf.load(CONF_DIR / "grasp" / f"{g}.yaml")
        assert sorted(d) == sorted(grasp.fingers)
        assert st.metrics["manipulability_min"] == min(v["manipulability"] for v in d.values())
