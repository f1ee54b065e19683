"""The printable parts of a hand: STL files written and read back, the checks made of them,
the lap joints of every link and the palm's posts, and the bill of materials' drives."""
from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from stages.lib.geometry import so3
from stages.lib.geometry.mesh import mesh_mass_properties
from stages.lib.geometry.stl import closed_and_oriented, read_stl, vertex_manifold, write_stl
from stages.lib.hands import bom
from stages.lib.hands import fabrication as fab
from stages.lib.hands.fabrication_check import components, corners, rigid_fit
from stages.lib.hands.morphology import Finger, Hand, random_hand

m3d = pytest.importorskip("manifold3d")


def _cube_mesh() -> tuple[np.ndarray, np.ndarray]:
    return fab.mesh(m3d.Manifold.cube((10.0, 20.0, 30.0), True))


def test_an_stl_round_trip_keeps_a_closed_oriented_solid_and_its_volume(tmp_path):
    V, T = _cube_mesh()
    write_stl(tmp_path / "c.stl", V, T, "cube")
    V2, T2 = read_stl(tmp_path / "c.stl")
    assert len(V2) == len(V) and len(T2) == len(T)
    assert closed_and_oriented(T2) and components(T2, len(V2)) == 1
    assert mesh_mass_properties(V2, T2)[0] == pytest.approx(6000.0, rel=1e-6)
    assert (tmp_path / "c.stl").stat().st_size == 84 + 50 * len(T)
    # file order is kept corner for corner (the frame check pairs them)
    assert np.allclose(corners(tmp_path / "c.stl"), V[T], atol=1e-5)


def test_open_or_inconsistently_wound_meshes_are_refused():
    _, T = _cube_mesh()
    assert closed_and_oriented(T)
    assert not closed_and_oriented(T[1:])  # a hole
    flipped = T.copy()
    flipped[0] = flipped[0, ::-1]
    assert not closed_and_oriented(flipped)
    degenerate = T.copy()
    degenerate[0, 1] = degenerate[0, 0]
    assert not closed_and_oriented(degenerate)
    assert not closed_and_oriented(np.zeros((0, 3), int))


def test_two_solids_touching_at_a_point_are_not_vertex_manifold():
    V, T = _cube_mesh()
    assert vertex_manifold(T)
    # a second cube sharing one corner vertex with the first
    corner = int(np.argmax(V.sum(1)))
    V2 = 2.0 * V[corner] - V  # mirrored through that corner: shares it
    T2 = T[:, ::-1] + len(V)  # mirroring flips the winding back
    T2 = np.where(T2 == corner + len(V), corner, T2)
    both = np.vstack([T, T2])
    assert closed_and_oriented(both) and not vertex_manifold(both)


def test_two_solids_are_two_components():
    a = m3d.Manifold.cube((1.0, 1.0, 1.0))
    V, T = fab.mesh(a + a.translate((5.0, 0.0, 0.0)))
    assert components(T, len(V)) == 2


def test_the_rigid_fit_recovers_a_transform():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(200, 3))
    R = so3.to_matrix(so3.normalize(rng.normal(size=4)))
    t = rng.normal(size=3)
    T = rigid_fit(a, a @ R.T + t)
    assert np.allclose(T[:3, :3], R, atol=1e-12) and np.allclose(T[:3, 3], t, atol=1e-12)


def _hand_at(q_scale: float, seed: int = 0) -> tuple[Hand, np.ndarray]:
    hand = random_hand(np.random.default_rng(seed))
    rng = np.random.default_rng(seed + 1)
    q = q_scale * rng.uniform(-1.0, 1.0, size=(20, hand.nq))
    return hand, q


def _shared_in_laps(hand: Hand, parts: list, q0: np.ndarray, rho: list) -> float:
    """The largest volume (mm^3) the two parts of a joint share inside its lap."""
    poses = fab.link_poses(hand, q0)
    placed = {p.name: fab.placed(p.solid, poses[p.link]) for p in parts}
    S = fab.Solids(fab.Build())
    centres = iter(fab.joint_centres(hand, q0, rho))
    worst = 0.0
    for f in hand.fingers:
        for i in range(f.joints):
            c, r = next(centres)
            parent = "palm" if i == 0 else f"{f.name}_link{i - 1}"
            shared = placed[parent] ^ placed[f"{f.name}_link{i}"] ^ S.sphere(c, r)
            worst = max(worst, shared.volume())
    return worst


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_every_part_of_a_random_hand_is_one_closed_solid_and_its_joints_part(seed):
    """Whatever the joints' angles, the two halves of a joint share no volume: each keeps its
    side of the joint's plane within the lap, a gap apart. (Outside the laps links may meet
    where the model's capsules do: the catalogue's export checks its plans' first frames.)"""
    hand, q = _hand_at(1.0, seed)
    parts = fab.hand_parts(hand, fab.Build(), q)
    assert [p.name for p in parts] == ["palm"] + [f"{f.name}_link{i}" for f in hand.fingers
                                                  for i in range(f.joints)]
    for p in parts:
        V, T = fab.mesh(p.solid)
        assert closed_and_oriented(T) and vertex_manifold(T), p.name
        assert components(T, len(V)) == 1, p.name
    rho = fab.reaches(hand, q)
    for q0 in q[::5]:
        # (the solids are 48-gons about their axes: turned by an angle that is not a
        # multiple of 7.5 degrees, two facets can cross by microns, a sliver of well under
        # a 0.1 mm printer voxel)
        assert _shared_in_laps(hand, parts, q0, rho) <= 1e-3


def test_a_link_keeps_the_capsule_of_the_model_but_for_its_bores_and_gaps():
    f = Finger("f", [0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], [[0, 0, 1], [0, 1, 0], [0, 1, 0]],
               [0.04, 0.04, 0.03], -2.0, 2.0, 0.5, link_radius=0.006, tip_radius=0.008)
    S = fab.Solids(fab.Build())
    rho = fab.reach(f)
    v = fab.link_part(S, f, 1, rho).solid.volume() * 1e-9
    r, L = 0.006, 0.04
    capsule = np.pi * r * r * L + 4.0 / 3.0 * np.pi * r ** 3
    # laps at both ends: half of each end taken, a boss added, the bores removed
    assert 0.7 * capsule < v < 1.1 * capsule


def test_a_sharper_fold_reaches_further_and_a_straight_finger_the_least():
    f = Finger("f", [0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], [[0, 0, 1], [0, 0, 1], [0, 0, 1]],
               [0.05, 0.05, 0.05], -2.5, 2.5, 0.5, link_radius=0.006, tip_radius=0.008)
    straight = fab.reach(f, np.zeros((1, 3)))
    folded = fab.reach(f, np.array([[0.0, 2.0, 0.0]]))
    assert straight[1] == pytest.approx(1.5 * 0.006)
    # links 180 - 115 = 65 degrees apart: 1.1 r / sin(32.6 deg)
    assert folded[1] == pytest.approx(1.1 * 0.006 / np.sin(0.5 * (np.pi - 2.0)))
    assert folded[2] == straight[2]
    # never past half of a link
    assert fab.reach(f, np.array([[0.0, 3.1, 0.0]]))[1] == pytest.approx(0.025)


def test_a_finger_based_beyond_the_palm_rim_gets_a_post_to_the_plate():
    hand = random_hand(np.random.default_rng(4))
    for f in hand.fingers:
        f.base_pos = f.base_pos * (0.056 / np.linalg.norm(f.base_pos))  # rim at 0.05
    palm = fab.hand_parts(hand, fab.Build())[0]
    V, T = fab.mesh(palm.solid)
    assert closed_and_oriented(T) and components(T, len(V)) == 1


def test_hardware_that_does_not_fit_is_named():
    hand = random_hand(np.random.default_rng(0))
    with pytest.raises(ValueError, match="needs links of at least 7.4 mm radius"):
        fab.hand_parts(hand, fab.Build(bearing_outer_diameter=0.012))
    with pytest.raises(ValueError, match="shaft"):
        fab.hand_parts(hand, fab.Build(shaft_diameter=0.006))


SERVOS = [{"name": "small", "torque": 0.2, "speed": 12.0, "mass": 0.01},
          {"name": "big", "torque": 1.5, "speed": 6.0, "mass": 0.05}]


def test_each_drive_gets_the_lightest_servo_that_covers_its_peaks(tmp_path):
    hand = random_hand(np.random.default_rng(0), dofs=[2, 2, 2])
    t = np.linspace(0.0, 1.0, 11)
    q = np.outer(t, np.linspace(0.1, 0.6, hand.nq))  # speeds 0.1 .. 0.6 rad/s
    tau = np.zeros((11, hand.nq))
    tau[3] = np.linspace(0.05, 0.3, hand.nq)
    plan = bom.plan_peaks(t, q, tau)
    assert np.allclose(plan[1], np.linspace(0.1, 0.6, hand.nq))
    sim = [(np.full(hand.nq, 0.1), np.full(hand.nq, 1.0)),
           (np.full(hand.nq, 0.12), np.full(hand.nq, 7.0))]
    rows = bom.drives(hand, plan, sim, 1.5, SERVOS)
    for k, r in enumerate(rows):
        need_tau = 1.5 * max(tau[3, k], 0.12)
        assert r["torque_needed"] == pytest.approx(need_tau)
        assert r["speed_needed"] == pytest.approx(10.5)
        # 10.5 rad/s is beyond the big one (6 rad/s): only the small one may cover it
        assert r["servo"] == ("small" if need_tau <= 0.2 else "")
    bom.write_bom(tmp_path / "bom.csv", [{"name": "palm", "file": "parts/palm.stl",
                                          "volume": 1e-5, "mass": 0.012}],
                  [{"name": "shaft", "quantity": 6, "mass": 0.004}], rows, 1.5)
    lines = list(csv.reader(open(tmp_path / "bom.csv")))
    assert lines[0][0] == "kind" and [x[0] for x in lines[1:]] == ["part", "hardware"] + [
        "drive"] * hand.nq
    assert any(x[1] == "no listed servo covers it" for x in lines if x[0] == "drive")
    json.dumps(rows)  # plain data for fabrication.json
