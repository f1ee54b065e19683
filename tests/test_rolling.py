"""Härtl's rolling kinematics (stages.lib.hands.rolling): a fingertip rolled along an object's
motion stays in contact, with the tangent planes together and no slip, checked by finite
differences of the integrated trajectory; and the rolling rates solve the nine equations
exactly for a three-joint finger."""
from __future__ import annotations

import numpy as np

from stages.lib.geometry import so3
from stages.lib.geometry.shapes import Egg, Sphere
from stages.lib.hands.kinematics import finger_fk, point_jacobian
from stages.lib.hands.morphology import Finger
from stages.lib.hands.rolling import integrate, rates


def finger() -> Finger:
    return Finger("f", base_pos=[0.0, 0.0, 0.0], base_quat=so3.identity(),
                  axes=[[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [0.0, -1.0, 0.0]],
                  lengths=[0.02, 0.055, 0.054], q_min=-3.0, q_max=3.0, tau_max=1.0,
                  link_radius=0.006, tip_radius=0.01)


def touching(f: Finger, shape, q0: np.ndarray, u_dir: np.ndarray):
    """The object placed (unrotated) so that it touches the fingertip at u from outside: the
    contact on the object is the point whose outward normal is -n_tip."""
    st = finger_fk(f, q0[None])
    u0 = f.tip_radius * u_dir / np.linalg.norm(u_dir)
    c = st.tip[0] + st.R_tip[0] @ u0
    n_t = st.R_tip[0] @ u0 / f.tip_radius
    # the object's surface point with outward normal -n_t, found on a sphere of directions
    dirs = -n_t
    r0 = shape.project(dirs[None] * 1.0)[0][0]
    for _ in range(50):  # walk r0 until its normal is -n_t
        n = shape.project(r0[None])[1][0]
        r0 = shape.project((r0 + 0.02 * (-n_t - n))[None])[0][0]
    return u0, r0, c - r0  # object position so that p_o + r0 = c


def test_rolled_fingertip_keeps_contact_without_slip():
    f = finger()
    for shape in (Sphere(0.03), Egg(0.025, 0.04)):
        q0 = np.array([0.2, 0.4, -0.9])
        u0, r0, p0 = touching(f, shape, q0, np.array([0.8, 0.5, 0.2]))
        T, dt = 15, 0.05  # short of the stretched finger (joints 2 and 3 in line)
        t = dt * np.arange(T)
        w = np.array([0.3, -0.5, 0.4])  # rad/s about the object's centre
        v = np.array([0.004, -0.002, 0.003])  # m/s
        p = p0 + v * t[:, None]
        quat = so3.exp(w * t[:, None])
        out = integrate(f, shape, q0, u0, r0, t, p, quat, substeps=8)
        R = so3.to_matrix(quat)
        obj_pt = p + np.einsum("tab,tb->ta", R, out.r)
        assert np.abs(np.linalg.norm(out.u, axis=1) - f.tip_radius).max() < 1e-12
        assert np.abs(shape.signed_distance(out.r)).max() < 1e-9
        # one point of contact on both bodies, with the tangent planes together
        assert np.linalg.norm(out.contact - obj_pt, axis=1).max() < 2e-5
        st = finger_fk(f, out.q)
        n_t = np.einsum("tab,tb->ta", st.R_tip, out.u) / f.tip_radius
        n_o = np.einsum("tab,tb->ta", R, shape.project(out.r)[1])
        assert np.abs(n_t + n_o).max() < 2e-3
        # no slip: over each step the two material points of the contact move alike, up to
        # the second-order parting of rolling surfaces (the rolled step squared over the
        # radii of curvature); a slide would part them at first order
        obj_next = p[1:] + np.einsum("tab,tb->ta", R[1:], out.r[:-1])
        fin_next = st.tip[1:] + np.einsum("tab,tb->ta", st.R_tip[1:], out.u[:-1])
        slip = np.linalg.norm((obj_next - obj_pt[:-1]) - (fin_next - out.contact[:-1]),
                              axis=1)
        rolled = np.linalg.norm(np.diff(out.r, axis=0), axis=1)
        assert np.all(slip <= rolled**2 / f.tip_radius + 1e-9)
        assert slip.max() < 0.05 * rolled.max()
        # the contact does roll: it moves over both surfaces
        assert np.linalg.norm(out.r[-1] - out.r[0]) > 1e-3
        assert out.residual.max() < 1e-6


def test_rates_solve_the_nine_equations_for_three_joints():
    f = finger()
    shape = Egg(0.025, 0.04)
    q0 = np.array([-0.3, 0.5, -1.1])
    u0, r0, p0 = touching(f, shape, q0, np.array([0.9, -0.3, 0.3]))
    w, v = np.array([0.2, 0.1, -0.7]), np.array([-0.01, 0.0, 0.02])
    dq, du, dr, res = rates(f, shape, q0, u0, r0, np.eye(3), p0, v, w)
    assert res < 1e-12
    st = finger_fk(f, q0[None])
    c = st.tip[0] + st.R_tip[0] @ u0
    J = point_jacobian(st, c[None], f)[0]
    assert np.allclose(J @ dq, v + np.cross(w, c - p0), atol=1e-12)  # no slip (2.21)
    assert np.allclose(st.R_tip[0] @ du, dr, atol=1e-12)  # tangential (2.24), R_o = I
    assert abs(u0 @ du) < 1e-15 and abs(shape.project(r0[None])[1][0] @ dr) < 1e-12


def test_integration_stops_at_the_first_frame_it_is_told_to():
    f = finger()
    shape = Sphere(0.03)
    q0 = np.array([0.2, 0.4, -0.9])
    u0, r0, p0 = touching(f, shape, q0, np.array([0.8, 0.5, 0.2]))
    T, dt = 15, 0.05
    t = dt * np.arange(T)
    w = np.array([0.3, -0.5, 0.4])
    p = p0 + np.array([0.004, -0.002, 0.003]) * t[:, None]
    quat = so3.exp(w * t[:, None])
    full = integrate(f, shape, q0, u0, r0, t, p, quat)
    # a bound the rolled joint 1 crosses part way
    moved = np.abs(full.q[:, 0] - q0[0])
    bound = 0.5 * moved.max()
    first = int(np.flatnonzero(moved > bound)[0])
    calls = []

    def stop(q_a, q_b, residual):
        calls.append(residual)
        return bool(abs(q_b[0] - q0[0]) > bound)

    part = integrate(f, shape, q0, u0, r0, t, p, quat, stop=stop)
    assert 1 < first < T - 1
    assert len(part.q) == first + 1 and len(calls) == first
    assert np.array_equal(part.q, full.q[:first + 1])
    assert np.array_equal(part.r, full.r[:first + 1])
    assert np.array_equal(part.residual, full.residual[:first + 1])
