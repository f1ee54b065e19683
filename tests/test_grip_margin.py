"""Grip to spare in the exact force solve (stages.lib.floating_model.postprocess.FrameForces with a
margin): the forces of a frame inside a stated fraction of their friction cones, pressing
with a least normal force, their joint torques within the drives' share; and the torque map
the whole-hand stage gives it (stages.lib.whole_hand_model.solve.torque_map) against the plan's own
joint torques."""
from __future__ import annotations

import numpy as np
import pytest

from stages.lib.floating_model.postprocess import FrameForces
from stages.lib.geometry import so3
from stages.lib.whole_hand_model.problem import WholeHandState
from stages.lib.whole_hand_model.solve import hand_checks, torque_map
from tests.test_whole_hand_terms import random_problem

MU, R, MASS = 0.8, 0.03, 0.1
WEIGHT = np.array([0.0, 0.0, MASS * 9.81, 0.0, 0.0, 0.0])  # what the contacts must supply


def equator_grasp(n: int = 3):
    """n contacts round a sphere's equator: inward axes, tangent bases, lever arms."""
    a = 2 * np.pi * np.arange(n) / n
    r = R * np.c_[np.cos(a), np.sin(a), np.zeros(n)]
    axis = -r / R
    return axis, so3.tangent_basis(axis), so3.skew(r)


def ratios(f: np.ndarray, axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    fn = np.einsum("ja,ja->j", f, axis)
    ft = np.linalg.norm(f - fn[:, None] * axis, axis=1)
    return ft / (MU * fn), fn


def solve(prog: FrameForces, **kw):
    axis, tangent, arm = equator_grasp()
    return prog.solve(np.ones(3, bool), axis, tangent, arm, np.zeros((3, 3)), WEIGHT, **kw)


def test_the_nearest_forces_sit_on_the_cone_edge_and_the_margin_moves_them_inside():
    axis, *_ = equator_grasp()
    plain = FrameForces(3, np.full(3, MU), 1.0, R)
    f, slack, _ = solve(plain)
    assert np.abs(slack).max() < 1e-7
    assert ratios(f, axis)[0].max() == pytest.approx(1.0, abs=1e-4)
    narrow = FrameForces(3, np.full(3, MU), 1.0, R, margin=True)
    f, slack, _ = solve(narrow, fraction=np.full(3, 0.6), floor=np.full(3, 0.3))
    ratio, fn = ratios(f, axis)
    assert np.abs(slack).max() < 1e-7  # still exactly balanced
    assert ratio.max() <= 0.6 + 1e-6
    assert fn.min() >= 0.3 - 1e-7
    # the squeeze is internal: the forces still sum to the weight's counterpart
    assert np.allclose(f.sum(axis=0), WEIGHT[:3], atol=1e-7)


def test_a_margin_the_drives_cannot_give_leaves_a_residual():
    """Torques tau = G vec(f) capped: here G takes each normal force as one joint's torque,
    capped below the squeeze a 0.3 margin needs, so the frame is not balanced within it."""
    axis, *_ = equator_grasp()
    G = np.zeros((3, 9))
    for j in range(3):
        G[j, 3 * j:3 * j + 3] = axis[j]
    narrow = FrameForces(3, np.full(3, MU), 1.0, R, margin=True, n_joints=3)
    # need: |f_t| = weight / 3 per contact <= 0.3 * 0.8 * f_n, so f_n >= 1.36 N
    f, slack, _ = solve(narrow, fraction=np.full(3, 0.3), torque_map=G,
                        tau_max=np.full(3, 1.0))
    assert np.abs(slack).max() > 1e-3
    f, slack, _ = solve(narrow, fraction=np.full(3, 0.3), torque_map=G,
                        tau_max=np.full(3, 2.0))
    assert np.abs(slack).max() < 1e-7
    assert np.abs(G @ f.ravel()).max() <= 2.0 + 1e-6
    assert ratios(f, axis)[0].max() <= 0.3 + 1e-6


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("coupled", [False, True])
def test_the_torque_map_gives_the_plans_joint_torques(seed, coupled):
    model, x = random_problem(seed, coupled=coupled)
    s = WholeHandState(model, x)
    G = torque_map(s)
    f = s.floating.f * s.floating.c[..., None]
    tau = np.einsum("tka,ta->tk", G, f.reshape(model.T, -1))
    assert np.allclose(tau, hand_checks(s)["joint_torque"], atol=1e-12)
