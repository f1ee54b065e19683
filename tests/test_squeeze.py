"""The track controller's internal squeeze (stages.lib.physics.squeeze): forces in the null space of
the grasp map that bring every contact force inside a narrowed cone and above a floor, the
smallest such; and the Jacobians that turn them into joint torques, against finite
differences of MuJoCo's own kinematics."""
from __future__ import annotations

import numpy as np
import pytest

from stages.lib.physics.squeeze import Squeeze

from tests.test_simulate import CENTRE, held_scene


def ring(n: int, below_deg: float, radius: float = 0.03):
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    el = -np.radians(below_deg)
    out = np.stack([np.cos(a) * np.cos(el), np.sin(a) * np.cos(el), np.full(n, np.sin(el))], 1)
    return radius * out, -out  # contact points from the centre, inward normals


def check(r, n_in, f, F, mu, floor):
    c = f + F
    assert np.allclose(F.sum(axis=0), 0.0, atol=1e-7)
    assert np.allclose(np.cross(r, F).sum(axis=0), 0.0, atol=1e-8)
    cn = np.einsum("ni,ni->n", c, n_in)
    ct = np.linalg.norm(c - cn[:, None] * n_in, axis=1)
    assert np.all(cn >= floor - 1e-6)
    assert np.all(ct <= mu * cn + 1e-6)


def test_a_plan_on_the_cone_edge_gets_the_smallest_internal_squeeze():
    r, n_in = ring(3, 0.0)
    # the weight (0.3 N) carried by friction alone, on the edge of a mu = 0.5 cone
    f = np.tile([0.0, 0.0, 0.1], (3, 1)) + 0.2 * n_in
    F, ok = Squeeze(3).solve(r, n_in, f, np.ones(3, bool), np.full(3, 0.3), 0.0)
    assert ok
    check(r, n_in, f, F, 0.3, 0.0)
    # the smallest: each normal force grows to |tangential| / 0.3 and no more
    cn = np.einsum("ni,ni->n", f + F, n_in)
    assert np.allclose(cn, 0.1 / 0.3, rtol=1e-4)


def test_forces_already_inside_get_no_squeeze_and_the_floor_is_met():
    r, n_in = ring(4, 30.0)
    f = 2.0 * n_in
    F, ok = Squeeze(4).solve(r, n_in, f, np.ones(4, bool), np.full(4, 0.5), 0.5)
    assert ok and np.abs(F).max() < 1e-6
    # below the equator by more than the cone's half-angle, a squeeze would lift the object:
    # no internal force presses harder there
    F, ok = Squeeze(4).solve(r, n_in, 0.01 * n_in, np.ones(4, bool), np.full(4, 0.5), 0.5)
    assert not ok
    r, n_in = ring(4, 0.0)
    F, ok = Squeeze(4).solve(r, n_in, 0.01 * n_in, np.ones(4, bool), np.full(4, 0.5), 0.5)
    assert ok
    check(r, n_in, 0.01 * n_in, F, 0.5, 0.5)
    assert np.allclose(F, 0.49 * n_in, atol=1e-5)  # along the normals, to the floor


def test_inactive_contacts_carry_no_squeeze_and_an_impossible_one_is_reported():
    r, n_in = ring(3, 0.0)
    active = np.array([True, True, False])
    f = np.zeros((3, 3))
    F, ok = Squeeze(3).solve(r, n_in, f, active, np.full(3, 0.5), 0.3)
    # two contacts 120 degrees apart cannot squeeze without a net force: none found
    assert not ok and np.all(F == 0.0)
    r2, n2 = ring(2, 0.0)
    F, ok = Squeeze(2).solve(r2, n2, np.zeros((2, 3)), np.ones(2, bool), np.full(2, 0.5), 0.3)
    assert ok and np.allclose(F, 0.3 * n2, atol=1e-6)  # two opposed fingers press 0.3 N


def test_contact_point_jacobians_match_finite_differences_of_the_kinematics():
    import mujoco

    scene, q, _ = held_scene()
    tips = scene.tip_positions(q[None])[0]
    points = CENTRE + 0.7 * (tips - CENTRE)  # points on each tip body, towards the object
    fingers = np.arange(len(tips))
    J = scene.tip_jacobians(q, points, fingers)
    # the points in their bodies' frames, carried by the kinematics at perturbed q
    body = [int(scene.model.site_bodyid[s]) for s in scene.tip_sites]
    scene.set_hand(q)
    mujoco.mj_kinematics(scene.model, scene.data)
    local = [scene.data.xmat[b].reshape(3, 3).T @ (p - scene.data.xpos[b])
             for b, p in zip(body, points)]

    def world(qq):
        scene.set_hand(qq)
        mujoco.mj_kinematics(scene.model, scene.data)
        return np.array([scene.data.xpos[b] + scene.data.xmat[b].reshape(3, 3) @ l
                         for b, l in zip(body, local)])

    h = 1e-6
    fd = np.stack([(world(q + h * e) - world(q - h * e)) / (2 * h) for e in np.eye(len(q))],
                  axis=-1)
    assert np.allclose(J, fd, atol=1e-7)
