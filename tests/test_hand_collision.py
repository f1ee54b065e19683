"""Penetration (positive when overlapping) against closed forms, separated and overlapping."""
from __future__ import annotations

import numpy as np
import pytest

from stages.lib.geometry import so3
from stages.lib.geometry.shapes import Box
from stages.lib.hands import collision as col

I3 = np.eye(3)


def seg_seg_distance(a0, a1, b0, b1, n=20001):
    """Reference by dense sampling plus local refinement (segments are short here)."""
    s = np.linspace(0, 1, n)
    A = a0 + s[:, None] * (a1 - a0)
    # closest point on segment b for each sample of a (closed form for point-segment)
    d = b1 - b0
    t = np.clip(((A - b0) @ d) / (d @ d), 0, 1)
    B = b0 + t[:, None] * d
    return np.linalg.norm(A - B, axis=1).min()


@pytest.mark.parametrize("offset", [0.05, 0.015, 0.004])
def test_capsule_capsule_crossed(offset):
    r1, r2, L = 0.01, 0.008, 0.08
    g1, R1, p1 = col.capsule_x(r1, L)
    g2, R2, p2 = col.capsule_x(r2, L)
    # capsule 2 along y, crossing above capsule 1's middle at height `offset`
    Rz = so3.to_matrix(so3.from_axis_angle(np.array([0, 0, 1.0]), np.pi / 2))
    base2 = np.array([0.04, -0.04, offset])
    c = col.query(g1, col.transform(R1, p1), g2, col.transform(Rz @ R2, base2 + Rz @ p2))
    assert c.penetration == pytest.approx(r1 + r2 - offset, abs=1e-6)
    assert np.allclose(np.abs(c.normal), [0, 0, 1], atol=1e-6)


@pytest.mark.parametrize("gap", [0.03, -0.005])
def test_capsule_capsule_parallel_offset_ends(gap):
    r, L = 0.01, 0.05
    g, R, p = col.capsule_x(r, L)
    # second capsule starts beyond the first's end, along the same line
    base2 = np.array([L + 2 * r + gap, 0.0, 0.0])
    c = col.query(g, col.transform(R, p), g, col.transform(R, base2 + p))
    assert c.penetration == pytest.approx(-gap, abs=1e-6)


@pytest.mark.parametrize("z", [0.05, 0.012])
def test_capsule_sphere(z):
    r, L, rs = 0.01, 0.06, 0.005
    g, R, p = col.capsule_x(r, L)
    centre = np.array([0.02, 0.0, z])
    c = col.query(g, col.transform(R, p), col.sphere(rs), col.transform(I3, centre))
    assert c.penetration == pytest.approx(r + rs - z, abs=1e-6)
    assert np.allclose(c.point2, centre - np.array([0, 0, rs]), atol=1e-6)


@pytest.mark.parametrize("z", [0.06, 0.035])
def test_capsule_box(z):
    """A capsule lying flat above a box: the gap is z - r - the box's half height."""
    r, L = 0.01, 0.04
    g, R, p = col.capsule_x(r, L)
    h = np.array([0.05, 0.05, 0.03])
    c = col.query(col.box(h), col.transform(I3, np.zeros(3)), g,
                  col.transform(R, np.array([-0.02, 0.0, z]) + p))
    assert c.penetration == pytest.approx(h[2] + r - z, abs=1e-6)


@pytest.mark.parametrize("z", [0.03, 0.004])
def test_capsule_plane(z):
    """A tilted capsule over the table plane z = 0.01: its lowest point is at
    z_end - r with z_end the lower end of its segment."""
    r, L = 0.008, 0.05
    g, R, p = col.capsule_x(r, L)
    tilt = so3.to_matrix(so3.from_axis_angle(np.array([0, 1.0, 0]), np.radians(30)))
    base = np.array([0.0, 0.0, z])
    Rw = tilt @ R
    ends = base[:, None] + tilt @ np.array([[0, 0, 0], [L, 0, 0]]).T
    lowest = ends[2].min() - r
    c = col.query(col.halfspace([0, 0, 1], 0.01), col.transform(I3, np.zeros(3)), g,
                  col.transform(Rw, base + tilt @ p))
    assert c.penetration == pytest.approx(0.01 - lowest, abs=1e-6)


@pytest.mark.parametrize("centre", [[0.06, 0.0, 0.0], [0.02, 0.01, 0.0],
                                    [0.05, 0.04, 0.035]])
def test_sphere_against_a_mesh_hull(centre):
    """The hull of a box-shaped triangle mesh against a sphere: the box's closed form."""
    import open3d as o3d

    h = np.array([0.03, 0.02, 0.025])
    mesh = o3d.geometry.TriangleMesh.create_box(*(2 * h))
    verts = np.asarray(mesh.vertices) - h
    hull = col.convex_hull(verts)
    rs = 0.01
    c = col.query(hull, col.transform(I3, np.zeros(3)), col.sphere(rs),
                  col.transform(I3, np.asarray(centre, dtype=float)))
    sd = Box(h).signed_distance(np.asarray([centre], dtype=float))[0]
    assert c.penetration == pytest.approx(rs - sd, abs=1e-6)


def test_hand_self_collision_pairs_and_depths():
    from tests.test_hand_kinematics import load_hand

    hand = load_hand("karlsruhe")
    bodies = col.hand_bodies(hand, np.zeros(hand.nq))
    pairs = col.collision_pairs(bodies)
    names = {(bodies[a].name, bodies[b].name) for a, b in pairs}
    assert ("finger1_link1", "finger1_link2") not in names  # adjacent: excluded
    assert ("finger1_link2", "finger1_tip") not in names
    assert ("finger1_link0", "finger1_link2") in names
    # straight fingers, 86.6 mm apart: no contact
    assert max(c.penetration for _, _, c in col.self_penetrations(hand, np.zeros(9))) < 0
    # all three fingers bent inwards by 90 degrees at joint 2: the tips meet near the axis
    q = np.zeros(9)
    q[1::3] = -np.pi / 2
    deepest = max(col.self_penetrations(hand, q), key=lambda t: t[2].penetration)
    assert deepest[2].penetration > 0


def test_hand_against_an_object_uses_the_witness_normal():
    from tests.test_hand_kinematics import load_hand

    hand = load_hand("karlsruhe")
    from stages.lib.hands.kinematics import hand_fk

    tip = hand_fk(hand, np.zeros((1, 9)))[0, 0]
    r = 0.02
    centre = tip + np.array([0.0, 0.0, -(hand.fingers[0].tip_radius + r - 0.003)])
    res = dict(col.penetrations_with(hand, np.zeros(9), col.sphere(r), np.eye(3), centre))
    c = res["finger1_tip"]
    assert c.penetration == pytest.approx(0.003, abs=1e-6)
    assert np.allclose(c.normal, [0, 0, -1], atol=1e-6)


def test_broad_phase_sphere_beyond_plane_sphere_and_unbounded():
    from stages.lib.hands.collision import sphere_beyond

    p = np.array([[0.0, 0.0, 0.05], [0.0, 0.0, 0.012], [0.0, 0.0, 0.0105]])
    # the half-space z <= 0: a sphere of radius 0.01 is beyond eps = 1 mm above z = 0.011
    plane = (np.array([0.0, 0.0, 1.0]), 0.0)
    assert sphere_beyond(p, 0.01, 1e-3, plane=plane).tolist() == [True, True, False]
    # a ball of radius 0.02 about (0, 0, -0.02): clear once the centres are 0.031 apart
    centre = np.array([0.0, 0.0, -0.02])
    assert sphere_beyond(p, 0.01, 1e-3, centre=centre, radius=0.02).tolist() == [True, True,
                                                                                   False]
    # one centre per point (a body that moves over the keyframes)
    centres = np.array([[0.0, 0.0, 0.05], [0.0, 0.0, -0.02], [0.0, 0.0, -0.1]])
    assert sphere_beyond(p, 0.01, 1e-3, centre=centres, radius=0.02).tolist() == [False, True,
                                                                                    True]
    assert not sphere_beyond(p, 0.01, 1e-3).any()  # unbounded: always checked
