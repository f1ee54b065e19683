"""Every floating term's Jacobian against central finite differences at random states."""
from __future__ import annotations

import numpy as np
import pytest

from stages.lib.floating_model.problem import FloatingModel, FloatingState
from stages.lib.floating_model.terms import TERMS
from stages.lib.geometry import so3
from stages.lib.geometry.shapes import Box, Egg, Sphere
from stages.lib.optimisation.cost import check_jacobian


def random_model(shape, seed: int, T: int = 5, n_hand: int = 2, n_env: int = 1):
    rng = np.random.default_rng(seed)
    N = n_hand + n_env
    q_ref = so3.normalize(rng.normal(size=(T, 4)))
    q_ref = so3.continuous(so3.slerp(q_ref[0], q_ref[1], np.linspace(0, 1, T)))
    goal_frames = np.array([0, T - 1])
    model = FloatingModel(
        shape=shape, mass=0.2, inertia=np.diag([1e-4, 2e-4, 1.5e-4]),
        gravity=np.array([0, 0, -9.81]), dt=0.05, q_ref=q_ref, n_hand=n_hand, n_env=n_env,
        mu=np.array([0.8] * n_hand + [0.5] * n_env), table_height=0.01,
        goal_frames=goal_frames, goal_pos=rng.normal(size=(2, 3)) * 0.01,
        goal_quat=so3.normalize(rng.normal(size=(2, 4))), rot_scale=0.05,
        ce_frames=np.arange(1, T), ce_point=np.array([0.0, 0.0, -0.03]),
        ce_target=rng.normal(size=(T - 1, 3)) * 0.01, alpha=3.0, eta=1e-3, eps_f=1e-2,
        force_scale=0.7)
    L = model.layout
    p = rng.normal(size=(T, 3)) * 0.01
    delta = rng.normal(size=(T, 3)) * 0.3
    f = rng.normal(size=(T, N, 3)) * 0.5
    d = rng.normal(size=(T, N, 3))
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    r = shape.project(d * 0.1)[0] + rng.normal(size=(T, N, 3)) * 2e-3
    c = rng.uniform(0.1, 0.9, size=(T, N))
    return model, L.join(p, delta, f, r, c)


@pytest.mark.parametrize("shape", [Sphere(0.04), Box(np.array([0.03, 0.02, 0.025])),
                                   Egg(0.025, 0.04)], ids=lambda s: s.kind)
@pytest.mark.parametrize("name", sorted(TERMS))
def test_term_jacobian_matches_finite_differences(shape, name):
    for seed in range(3):
        model, x = random_model(shape, seed)
        term = TERMS[name]()
        n = model.layout.n

        def fun(z):
            res = term.evaluate(FloatingState(model, z), True)
            return res.r, res.jacobian(n)

        r, J = fun(x)
        assert r.size > 0 and J.shape == (r.size, n)
        err = check_jacobian(fun, x, h=1e-7, scale=np.ones_like(x))
        assert err <= 1e-5, f"{name} on {shape.kind}, seed {seed}: relative error {err:.2e}"


def test_keep_contact_asks_every_hand_contact_to_hold():
    """keepContact is 1 - c on the hand's contacts at every frame and leaves the table's
    contacts free: zero for a plan that keeps every finger on."""
    model, x = random_model(Sphere(0.04), 0)
    L = model.layout
    v = L.split(x)
    term = TERMS["keepContact"]()
    r = term.evaluate(FloatingState(model, x), False).r
    hand = ~model.is_env
    assert np.allclose(r, (1.0 - v["c"][:, hand]).ravel())
    c = v["c"].copy()
    c[:, hand] = 1.0
    c[:, ~hand] = 0.0
    x1 = L.join(v["p"], v["delta"], v["f"], v["r"], c)
    assert np.allclose(term.evaluate(FloatingState(model, x1), False).r, 0.0)
