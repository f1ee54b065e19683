"""Shared geometry against closed forms: SO(3), shapes, mass properties, the penalty g."""
from __future__ import annotations

import numpy as np
import pytest

from stages.lib.geometry import so3
from stages.lib.geometry.penalty import dg, g, sqrt_g
from stages.lib.geometry.shapes import Box, Capsule, Cylinder, Egg, Ellipsoid, Sphere

rng = np.random.default_rng(0)


# ---------------------------------------------------------------- SO(3)
def random_quats(n: int) -> np.ndarray:
    return so3.normalize(rng.normal(size=(n, 4)))


def test_exp_log_round_trip_including_small_and_half_turn_angles():
    axes = rng.normal(size=(200, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.concatenate([rng.uniform(0, np.pi - 1e-6, 194),
                             [0.0, 1e-12, 1e-7, np.pi - 1e-9, np.pi - 1e-4, 1e-3]])
    r = axes * angles[:, None]
    back = so3.log(so3.exp(r))
    assert np.allclose(back, r, atol=1e-9)
    q = random_quats(100)
    assert so3.quatdist(so3.exp(so3.log(q)), q).max() < 1e-9


def test_matrix_round_trip_and_rotation_agrees_with_matrix():
    q = random_quats(100)
    assert so3.quatdist(so3.from_matrix(so3.to_matrix(q)), q).max() < 1e-9
    v = rng.normal(size=(100, 3))
    assert np.allclose(so3.rotate(q, v), np.einsum("nij,nj->ni", so3.to_matrix(q), v))
    # half turns, where the trace is -1
    half = so3.from_axis_angle(np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [1, 1, 0]]),
                               np.full(4, np.pi))
    assert so3.quatdist(so3.from_matrix(so3.to_matrix(half)), half).max() < 1e-9


def test_quatdist_at_180_degrees_and_double_cover():
    a = so3.identity()
    b = so3.from_axis_angle(np.array([0.0, 1.0, 0.0]), np.pi)
    assert so3.quatdist(a, b) == pytest.approx(np.pi)
    q = random_quats(10)
    assert np.allclose(so3.quatdist(q, -q), 0.0, atol=1e-7)
    r = so3.from_axis_angle(np.array([0.0, 0.0, 1.0]), 0.3)
    assert np.allclose(so3.quatdist(q, so3.mul(r, q)), 0.3)


def test_slerp_endpoints_and_constant_speed():
    a, b = random_quats(2)
    s = np.linspace(0, 1, 11)
    path = so3.slerp(a, b, s)
    assert so3.quatdist(path[0], a) < 1e-9 and so3.quatdist(path[-1], b) < 1e-9
    steps = so3.quatdist(path[:-1], path[1:])
    assert np.allclose(steps, steps[0])


def test_angular_velocity_and_acceleration_of_a_known_motion():
    dt = 0.01
    t = np.arange(200) * dt
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    angle = 0.5 * t**2  # constant angular acceleration 1 rad/s^2 about a fixed axis
    q0 = random_quats(1)[0]
    q = so3.mul(so3.from_axis_angle(axis, angle), q0)
    w = so3.angular_velocity(q, dt)
    assert np.allclose(w[1:-1], t[1:-1, None] * axis, atol=1e-6)
    a = so3.angular_acceleration(q, dt)
    assert np.allclose(a[2:-2], axis, atol=1e-6)


def test_rpy_convention_matches_urdf():
    rpy = np.array([0.3, -0.4, 1.2])
    m = so3.to_matrix(so3.from_rpy(rpy))
    cx, sx, cy, sy, cz, sz = (np.cos(rpy[0]), np.sin(rpy[0]), np.cos(rpy[1]), np.sin(rpy[1]),
                              np.cos(rpy[2]), np.sin(rpy[2]))
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    assert np.allclose(m, Rz @ Ry @ Rx)
    assert np.allclose(so3.to_rpy(so3.from_rpy(rpy)), rpy)


# ---------------------------------------------------------------- penalty g
@pytest.mark.parametrize("eps", [1e-3, 0.5])
def test_g_is_c1_at_the_knots_and_dg_is_its_derivative(eps):
    for knot in (-eps, eps):
        lo, hi = knot - 1e-9 * eps, knot + 1e-9 * eps
        # the jump across the knot is no more than the slope (curvature) times the gap
        assert abs(g(lo, eps) - g(hi, eps)) <= 3 * dg(hi, eps) * (hi - lo) + 1e-18
        assert abs(dg(lo, eps) - dg(hi, eps)) <= 3 * 2.0 * (hi - lo) + 1e-15
    assert g(-eps, eps) == 0.0 and dg(-eps, eps) == 0.0
    assert g(eps, eps) == pytest.approx(4 * eps**2 / 3)
    assert dg(eps, eps) == pytest.approx(2 * eps)
    x = np.linspace(-2 * eps, 2 * eps, 101)
    h = 1e-6 * eps
    fd = (g(x + h, eps) - g(x - h, eps)) / (2 * h)
    assert np.allclose(dg(x, eps), fd, rtol=1e-6, atol=1e-9 * eps)
    assert np.all(g(x, eps) >= 0) and np.all(np.diff(g(x, eps)) >= 0)


def test_sqrt_g_residual_derivative():
    eps = 0.01
    x = np.linspace(-0.02, 0.02, 81)
    r, d = sqrt_g(x, eps)
    assert np.allclose(r**2, g(x, eps))
    h = 1e-8
    fd = (sqrt_g(x + h, eps)[0] - sqrt_g(x - h, eps)[0]) / (2 * h)
    inside = x > -eps + 1e-4
    assert np.allclose(d[inside], fd[inside], rtol=1e-5, atol=1e-7)
    assert np.all(d[x < -eps] == 0.0)


# ---------------------------------------------------------------- shapes
def _check_projection(shape, p):
    """Generic properties: closest point on the surface, normal unit and along p - x."""
    x, n, d = shape.project(p)
    assert np.allclose(np.linalg.norm(n, axis=-1), 1.0)
    assert np.allclose(np.abs(shape.project(x)[2]), 0.0, atol=1e-9)
    assert np.allclose(np.abs(d), np.linalg.norm(p - x, axis=-1), atol=1e-9)
    away = np.abs(d) > 1e-6
    assert np.allclose(((p - x) / d[:, None])[away], n[away], atol=1e-6)


def test_sphere_closed_form():
    s = Sphere(0.04)
    p = rng.normal(size=(100, 3)) * 0.05
    x, n, d = s.project(p)
    r = np.linalg.norm(p, axis=1)
    assert np.allclose(d, r - 0.04)
    assert np.allclose(n, p / r[:, None])
    assert np.allclose(x, 0.04 * p / r[:, None])


def test_box_closed_form_faces_edges_corners_inside():
    b = Box(np.array([0.03, 0.02, 0.01]))
    p = np.array([[0.05, 0.0, 0.0],      # off +x face
                  [0.04, 0.03, 0.0],     # off an edge
                  [0.04, 0.03, 0.02],    # off a corner
                  [0.0, 0.0, 0.005],     # inside, nearest +z face
                  [0.029, 0.0, 0.0],     # inside, nearest +x face
                  [0.0, -0.02, 0.0]])    # on the -y face
    x, n, d = b.project(p)
    assert np.allclose(d, [0.02, np.hypot(0.01, 0.01), np.sqrt(3) * 0.01, -0.005, -0.001, 0.0])
    assert np.allclose(x[1], [0.03, 0.02, 0.0]) and np.allclose(x[2], [0.03, 0.02, 0.01])
    assert np.allclose(n[0], [1, 0, 0]) and np.allclose(n[3], [0, 0, 1])
    assert np.allclose(n[5], [0, -1, 0])
    _check_projection(b, rng.normal(size=(300, 3)) * 0.03)


def test_cylinder_closed_form():
    c = Cylinder(0.02, 0.05)
    p = np.array([[0.03, 0.0, 0.0], [0.0, 0.0, 0.07], [0.03, 0.0, 0.06], [0.0, 0.015, 0.0],
                  [0.0, 0.0, 0.045]])
    x, n, d = c.project(p)
    assert np.allclose(d, [0.01, 0.02, np.hypot(0.01, 0.01), -0.005, -0.005])
    assert np.allclose(n[0], [1, 0, 0]) and np.allclose(n[1], [0, 0, 1])
    assert np.allclose(n[3], [0, 1, 0]) and np.allclose(n[4], [0, 0, 1])
    _check_projection(c, rng.normal(size=(300, 3)) * 0.04)


def test_capsule_closed_form():
    c = Capsule(0.004, 0.07)
    p = np.array([[0.01, 0.0, 0.0], [0.0, 0.0, 0.08], [0.002, 0.0, 0.03]])
    x, n, d = c.project(p)
    assert np.allclose(d, [0.006, 0.006, -0.002])
    assert np.allclose(x[1], [0, 0, 0.074])
    _check_projection(c, rng.normal(size=(300, 3)) * [0.01, 0.01, 0.08])


def _min_dist_sampled(points_on_surface, p):
    return np.min(np.linalg.norm(points_on_surface[None] - p[:, None], axis=-1), axis=1)


def test_ellipsoid_projection_is_the_nearest_surface_point():
    e = Ellipsoid(np.array([0.04, 0.03, 0.02]))
    u = rng.normal(size=(60000, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    surf = u * e.semi_axes
    p = np.vstack([rng.normal(size=(60, 3)) * 0.03, rng.normal(size=(40, 3)) * 0.01,
                   [[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.0, 0.0, 0.05]]])
    x, n, d = e.project(p)
    assert np.allclose(np.sum((x / e.semi_axes) ** 2, axis=1), 1.0, atol=1e-9)
    # no sampled surface point is nearer than the projection (up to the sampling density)
    assert np.all(np.abs(d) <= _min_dist_sampled(surf, p) + 1e-9)
    assert np.all(_min_dist_sampled(surf, p) - np.abs(d) < 2e-3)
    _check_projection(e, p)
    assert e.project(np.array([[0.0, 0.0, 0.0]]))[2][0] == pytest.approx(-0.02)


def test_egg_halves_and_centre_of_mass():
    a, b = 0.040, 0.025
    egg = Egg(b, a)
    c = egg.com_in_egg[2]
    assert c == pytest.approx(3 * (a - b) / 8)
    # top pole, bottom pole and equator, in the object (centre-of-mass) frame
    p = np.array([[0.0, 0.0, a - c + 0.01], [0.0, 0.0, -b - c - 0.01], [b + 0.01, 0.0, -c]])
    x, n, d = egg.project(p)
    assert np.allclose(d, 0.01)
    assert np.allclose(n, [[0, 0, 1], [0, 0, -1], [1, 0, 0]], atol=1e-9)
    _check_projection(egg, rng.normal(size=(200, 3)) * 0.03)


def test_analytic_mass_properties():
    m, I = Sphere(0.04).mass_properties(1000.0)
    assert m == pytest.approx(1000 * 4 / 3 * np.pi * 0.04**3)
    assert np.allclose(I, 0.4 * m * 0.04**2 * np.eye(3))
    m, I = Box(np.array([0.03, 0.02, 0.01])).mass_properties(500.0)
    assert m == pytest.approx(500 * 0.06 * 0.04 * 0.02)
    assert I[0, 0] == pytest.approx(m * (0.04**2 + 0.02**2) / 12)


@pytest.mark.parametrize("shape,box", [
    (Capsule(0.01, 0.03), [0.01, 0.01, 0.04]),
    (Egg(0.025, 0.04), [0.025, 0.025, 0.046]),
    (Cylinder(0.02, 0.03), [0.02, 0.02, 0.03]),
    (Ellipsoid(np.array([0.03, 0.02, 0.01])), [0.03, 0.02, 0.01])],
    ids=lambda s: getattr(s, "kind", ""))
def test_mass_properties_against_monte_carlo(shape, box):
    """Volume and inertia about the centre of mass from uniform samples of the solid."""
    n = 400_000
    R = shape.bounding_radius()
    half = np.asarray(box) * 1.01
    pts = rng.uniform(-half, half, size=(n, 3))
    inside = pts[shape.signed_distance(pts) < 0]
    vol = np.prod(2 * half) * len(inside) / n
    assert vol == pytest.approx(shape.volume(), rel=0.01)
    com = inside.mean(axis=0)
    assert np.linalg.norm(com) < 0.01 * R  # the object frame is at the centre of mass
    r2 = np.sum(inside**2, axis=1)
    I = (r2[:, None, None] * np.eye(3) - inside[:, :, None] * inside[:, None, :]).mean(axis=0)
    assert np.allclose(I, shape.unit_inertia(), rtol=0.02, atol=0.02 * np.trace(I) / 3)


# ---------------------------------------------------------------- meshes
def test_shipped_sphere_mesh_agrees_with_the_analytic_sphere():
    from stages.lib.geometry.mesh import MeshShape

    mesh = MeshShape.from_file("sphere_r40mm.ply")
    sphere = Sphere(0.04)
    # resolution: how far the flat facets fall inside the sphere they are inscribed in
    tri = mesh.vertices[mesh.triangles]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    resolution = 0.04 - np.min(np.abs(np.einsum("fi,fi->f", normal, tri[:, 0])))
    assert 0 < resolution < 2e-3
    p = rng.normal(size=(500, 3)) * 0.05
    _, n_m, d_m = mesh.project(p)
    _, n_s, d_s = sphere.project(p)
    assert np.max(np.abs(d_m - d_s)) <= resolution + 1e-6  # float32 inside open3d
    far = np.abs(d_s) > 0.005
    assert np.min(np.einsum("ni,ni->n", n_m[far], n_s[far])) > np.cos(np.radians(15))
    m_mesh, I_mesh = mesh.mass_properties(500.0)
    m_sph, I_sph = sphere.mass_properties(500.0)
    assert m_mesh == pytest.approx(m_sph, rel=3 * resolution / 0.04)
    assert np.allclose(I_mesh, I_sph, rtol=5 * resolution / 0.04)
    assert np.linalg.norm(mesh.vertices.mean(axis=0)) < 1e-6


@pytest.mark.parametrize("shape,scale", [
    (Sphere(0.04), 0.05), (Box(np.array([0.03, 0.02, 0.01])), 0.04),
    (Cylinder(0.02, 0.03), 0.04), (Capsule(0.01, 0.03), 0.04),
    (Ellipsoid(np.array([0.04, 0.03, 0.02])), 0.05), (Egg(0.025, 0.04), 0.05)],
    ids=lambda s: getattr(s, "kind", ""))
def test_normal_jacobian_matches_finite_differences(shape, scale):
    """dn/dp (the Hessian of the signed distance), away from region boundaries."""
    p = rng.normal(size=(60, 3)) * scale
    n, J = shape.normal_jacobian(p)
    assert np.allclose(n, shape.project(p)[1])
    h = 1e-7
    fd = np.stack([(shape.project(p + h * e)[1] - shape.project(p - h * e)[1]) / (2 * h)
                   for e in np.eye(3)], axis=-1)
    err = np.abs(fd - J).max(axis=(1, 2)) / np.maximum(np.abs(fd).max(axis=(1, 2)), 1.0)
    # a point whose 2h-neighbourhood crosses a region boundary has a jump, not a derivative
    smooth = np.abs(fd).max(axis=(1, 2)) < 1e5
    assert smooth.mean() > 0.9
    assert err[smooth].max() < 1e-5
    # the gradient of the signed distance is the normal
    gd = np.stack([(shape.signed_distance(p + h * e) - shape.signed_distance(p - h * e)) / (2 * h)
                   for e in np.eye(3)], axis=-1)
    assert np.allclose(gd[smooth], n[smooth], atol=1e-5)


def test_left_jacobian_and_its_inverse():
    phi = np.vstack([rng.normal(size=(20, 3)), [[1e-6, 0, 0], [0, 0, 3.0]]])
    J = so3.left_jacobian(phi)
    assert np.allclose(J @ so3.left_jacobian_inv(phi), np.eye(3), atol=1e-9)
    h = 1e-7
    for k in range(len(phi)):
        for i in range(3):
            d = np.zeros(3)
            d[i] = h
            # exp(phi + d) exp(phi)^-1 = exp(J_l d)
            lhs = so3.log(so3.mul(so3.exp(phi[k] + d), so3.conj(so3.exp(phi[k])))) / h
            assert np.allclose(lhs, J[k][:, i], atol=1e-6)


def test_points_a_rounding_error_outside_a_face_keep_the_face_normal():
    b = Box(np.array([0.03, 0.03, 0.03]))
    p = np.array([[0.0, 2e-9, -0.03 - 1e-17], [0.03 + 1e-17, 0.0, 0.001]])
    _, n, d = b.project(p)
    assert np.allclose(n, [[0, 0, -1], [1, 0, 0]]) and np.allclose(d, 0.0, atol=1e-15)
    c = Cylinder(0.02, 0.03)
    _, n, _ = c.project(np.array([[0.0, 0.0, 0.03 + 1e-17], [0.02 + 1e-18, 0.0, 0.0]]))
    assert np.allclose(n, [[0, 0, 1], [1, 0, 0]])


def test_rpy_round_trip_at_gimbal_lock():
    for pitch in (np.pi / 2, -np.pi / 2):
        q = so3.from_rpy(np.array([0.4, pitch, -1.1]))
        back = so3.from_rpy(so3.to_rpy(q))
        assert so3.quatdist(back, q) < 1e-7


@pytest.mark.parametrize("shape", [Egg(0.025, 0.04), Ellipsoid(np.array([0.04, 0.03, 0.02])),
                                   Box(np.array([0.03, 0.02, 0.01]))], ids=lambda s: s.kind)
def test_surface_equals_project_and_normal_jacobian(shape):
    p = rng.normal(size=(50, 3)) * 0.04
    x, n, d, J = shape.surface(p)
    x0, n0, d0 = shape.project(p)
    n1, J1 = shape.normal_jacobian(p)
    assert np.allclose(x, x0) and np.allclose(n, n0) and np.allclose(d, d0)
    assert np.allclose(n, n1) and np.allclose(J, J1)
