"""The closed-form capsule penetrations against coal, pair by pair: separated, touching and
overlapping, crossed, parallel and collinear capsules, spheres, and half-spaces."""
from __future__ import annotations

import numpy as np
import pytest

from stages.lib.geometry import so3
from stages.lib.hands import capsules as cap
from stages.lib.hands import collision as col

_Z = np.array([0.0, 0.0, 1.0])


def coal_capsule(c, a, h, r):
    """The coal body of a capsule (centre, unit axis, half length, radius): coal's capsule
    lies along its frame's z."""
    if h <= 0:
        return col.sphere(r), col.transform(np.eye(3), c)
    axis = np.cross(_Z, a)
    angle = np.arctan2(np.linalg.norm(axis), _Z @ a)
    R = so3.to_matrix(so3.from_axis_angle(axis / max(np.linalg.norm(axis), 1e-12), angle)) \
        if np.linalg.norm(axis) > 1e-12 else (np.eye(3) if a[2] > 0 else np.diag([1, -1, -1.0]))
    import coal
    return coal.Capsule(r, 2 * h), col.transform(R, c)


def random_pairs(rng, M, h_zero=0.0, parallel=0.0):
    def unit(n):
        v = rng.normal(size=(n, 3))
        return v / np.linalg.norm(v, axis=1, keepdims=True)

    c1, c2 = rng.uniform(-0.03, 0.03, (M, 3)), rng.uniform(-0.03, 0.03, (M, 3))
    a1, a2 = unit(M), unit(M)
    par = rng.uniform(size=M) < parallel
    a2[par] = a1[par] * np.where(rng.uniform(size=par.sum()) < 0.5, 1.0, -1.0)[:, None]
    h1, h2 = rng.uniform(0.005, 0.03, M), rng.uniform(0.005, 0.03, M)
    h1[rng.uniform(size=M) < h_zero] = 0.0
    h2[rng.uniform(size=M) < h_zero] = 0.0
    r1, r2 = rng.uniform(0.003, 0.012, M), rng.uniform(0.003, 0.012, M)
    return c1, a1, h1, r1, c2, a2, h2, r2


@pytest.mark.parametrize("h_zero,parallel", [(0.0, 0.0), (0.3, 0.0), (0.0, 0.5)],
                         ids=["capsules", "with-spheres", "parallel"])
def test_capsule_capsule_agrees_with_coal(h_zero, parallel):
    rng = np.random.default_rng(4)
    args = random_pairs(rng, 300, h_zero, parallel)
    got = cap.capsule_capsule(*args)
    c1, a1, h1, r1, c2, a2, h2, r2 = args
    overlapping = 0
    for m in range(300):
        g1, T1 = coal_capsule(c1[m], a1[m], h1[m], r1[m])
        g2, T2 = coal_capsule(c2[m], a2[m], h2[m], r2[m])
        ref = col.query(g1, T1, g2, T2)
        assert got.penetration[m] == pytest.approx(ref.penetration, abs=1e-7), m
        overlapping += ref.penetration > 0
        # the witnesses are on the normal line, one radius from each axis, apart by -pen
        gap = (got.point2[m] - got.point1[m]) @ got.normal[m]
        assert gap == pytest.approx(-got.penetration[m], abs=1e-9)
        assert np.linalg.norm(got.normal[m]) == pytest.approx(1.0)
        if ref.penetration < -1e-4:  # separated: the same direction and witnesses as coal
            assert np.allclose(got.normal[m], ref.normal, atol=1e-5), m
            assert np.allclose(got.point1[m], ref.point1, atol=1e-6), m
            assert np.allclose(got.point2[m], ref.point2, atol=1e-6), m
    assert 30 < overlapping < 270  # both cases were met


def test_collinear_capsules_and_coincident_spheres():
    c1 = np.array([[0.0, 0, 0], [0.0, 0, 0], [0.0, 0, 0]])
    a = np.array([[1.0, 0, 0]] * 3)
    c2 = np.array([[0.05, 0, 0], [0.0, 0, 0], [0.0, 0.0, 0.0]])
    h1 = np.array([0.01, 0.01, 0.0])
    h2 = np.array([0.01, 0.01, 0.0])
    r = np.array([0.005, 0.005, 0.004])
    got = cap.capsule_capsule(c1, a, h1, r, c2, a, h2, r)
    # end to end 0.03 apart; the same capsule (any normal); the same sphere
    assert np.allclose(got.penetration, [0.01 - 0.03, 0.01, 0.008])
    assert np.allclose(got.normal[0], [1, 0, 0])
    assert np.allclose(np.linalg.norm(got.normal, axis=1), 1.0)
    assert np.all(np.isfinite(got.point1)) and np.all(np.isfinite(got.point2))


def test_capsule_halfspace_agrees_with_coal():
    rng = np.random.default_rng(7)
    M = 200
    c1, a1, h1, r1, *_ = random_pairs(rng, M, h_zero=0.2)
    n = np.array([0.3, -0.2, 0.9])
    n /= np.linalg.norm(n)
    d = 0.004
    got = cap.capsule_halfspace(c1, a1, h1, r1, n, d)
    hs = col.halfspace(n, d)
    eye = col.transform(np.eye(3), np.zeros(3))
    for m in range(M):
        g1, T1 = coal_capsule(c1[m], a1[m], h1[m], r1[m])
        ref = col.query(g1, T1, hs, eye)
        assert got.penetration[m] == pytest.approx(ref.penetration, abs=1e-7), m
        assert np.allclose(got.normal[m], ref.normal, atol=1e-6)
        assert (got.point2[m] - got.point1[m]) @ got.normal[m] == pytest.approx(
            -got.penetration[m], abs=1e-9)
        assert got.point2[m] @ n == pytest.approx(d)


def test_segment_closest_is_the_minimum():
    """No point pair of a dense grid over both parameters is closer."""
    rng = np.random.default_rng(2)
    grid = np.linspace(0, 1, 401)
    for _ in range(20):
        p1, d1, p2, d2 = rng.normal(size=(4, 3))
        s, t = cap.segment_closest(p1[None], d1[None], p2[None], d2[None])
        best = np.linalg.norm((p1 + grid[:, None, None] * d1)
                              - (p2 + grid[None, :, None] * d2), axis=2).min()
        got = np.linalg.norm(p1 + s[0] * d1 - p2 - t[0] * d2)
        assert got <= best + 1e-12


@pytest.mark.parametrize("h_zero", [0.0, 1.0], ids=["capsules", "spheres"])
def test_capsule_box_agrees_with_coal(h_zero):
    rng = np.random.default_rng(11)
    M = 300
    c1, a1, h1, r1, *_ = random_pairs(rng, M, h_zero=h_zero)
    half = np.array([0.02, 0.012, 0.016])
    box_c = rng.uniform(-0.01, 0.01, (M, 3))
    box_R = so3.to_matrix(so3.normalize(rng.normal(size=(M, 4))))
    got = cap.capsule_box(c1, a1, h1, r1, box_c, box_R, half)
    g2 = col.box(half)
    deep = 0
    for m in range(M):
        g1, T1 = coal_capsule(c1[m], a1[m], h1[m], r1[m])
        ref = col.query(g1, T1, g2, col.transform(box_R[m], box_c[m]))
        assert (got.point2[m] - got.point1[m]) @ got.normal[m] == pytest.approx(
            -got.penetration[m], abs=1e-9)
        if ref.penetration > r1[m]:  # the axis inside the box: its deepest point's depth
            deep += 1
            assert r1[m] < got.penetration[m] <= ref.penetration + 1e-7, m
            continue
        assert got.penetration[m] == pytest.approx(ref.penetration, abs=1e-7), m
        if ref.penetration < -1e-4:
            assert np.allclose(got.normal[m], ref.normal, atol=1e-5), m
            assert np.allclose(got.point2[m], ref.point2, atol=1e-6), m
    assert deep > 5


def test_box_signed_distance_inside_and_out():
    half = np.array([0.02, 0.01, 0.03])
    p = np.array([[0.0, 0.0, 0.0], [0.019, 0.0, 0.0], [0.03, 0.02, 0.0], [0.0, 0.0, -0.05]])
    sd, grad, near = cap.box_signed_distance(p, half)
    assert np.allclose(sd, [-0.01, -0.001, np.hypot(0.01, 0.01), 0.02])
    assert np.allclose(grad[1], [1, 0, 0]) and np.allclose(grad[3], [0, 0, -1])
    assert np.allclose(near[1], [0.02, 0, 0]) and np.allclose(near[2], [0.02, 0.01, 0])


def test_contacts_mixes_closed_forms_and_coal_in_one_batch():
    """collision.contacts over one batch of every kind, per pair geometries: capsules and
    spheres against capsules, half-spaces, boxes (axes inside them too) and an ellipsoid,
    and a box against a sphere (both from coal); every pair as coal answers it alone."""
    import coal

    rng = np.random.default_rng(5)
    link = col.capsule_x(0.006, 0.04)[0]
    tip = col.sphere(0.008)
    others = [link, tip, col.halfspace([0.2, 0.1, 1.0], 0.003), col.box([0.03, 0.02, 0.025]),
              coal.Ellipsoid(0.03, 0.02, 0.015)]
    g1, g2 = [], []
    for a in (link, tip):
        for b in others:
            g1 += [a] * 12
            g2 += [b] * 12
    g1 += [col.box([0.01, 0.02, 0.01])] * 12
    g2 += [tip] * 12
    M = len(g1)
    R1 = so3.to_matrix(so3.normalize(rng.normal(size=(M, 4))))
    R2 = so3.to_matrix(so3.normalize(rng.normal(size=(M, 4))))
    P1, P2 = rng.uniform(-0.03, 0.03, (M, 3)), rng.uniform(-0.005, 0.005, (M, 3))
    got = col.contacts(g1, R1, P1, g2, R2, P2)
    for m in range(M):
        ref = col.query(g1[m], col.transform(R1[m], P1[m]), g2[m],
                        col.transform(R2[m], P2[m]))
        assert got.penetration[m] == pytest.approx(ref.penetration, abs=1e-7), m
        if ref.penetration < -1e-4:
            assert np.allclose(got.normal[m], ref.normal, atol=1e-5), m
