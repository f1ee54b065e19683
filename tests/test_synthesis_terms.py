"""Synthesis terms: Jacobians against finite differences, and recovery of a known finger."""
from __future__ import annotations

import numpy as np
import pytest

from stages.lib.geometry import so3
from stages.lib.hands.kinematics import finger_fk, tip_point
from stages.lib.optimisation.cost import CostSum, check_jacobian
from stages.lib.optimisation.solver import levenberg_marquardt
from stages.lib.mechanism.problem import TERMS, FingerSpec, SynthesisModel, SynthesisState


def random_problem(seed: int, K: int = 5, joints=(2, 3)):
    rng = np.random.default_rng(seed)
    specs = [FingerSpec(f"f{i}", k, so3.normalize(rng.normal(size=4)), np.full(k, -1.0),
                        np.full(k, 1.0), np.full(k, 0.5), 0.006, 0.008)
             for i, k in enumerate(joints)]
    model = SynthesisModel(specs, np.cumsum(rng.uniform(0.1, 0.4, size=K)),
                           rng.normal(size=(K, len(joints), 3)) * 0.05,
                           rng.uniform(0.05, 0.95, size=(K, len(joints))), l_min=0.03,
                           palm_radius=0.04, eps=0.01,
                           forces=rng.normal(size=(K, len(joints), 3)), force_scale=0.8,
                           lam=0.01)
    blocks = []
    for k in joints:
        blocks.append({"b": rng.normal(size=3) * 0.03, "a": rng.normal(size=(k, 3)),
                       "l": rng.uniform(0.01, 0.06, size=k),
                       "q": rng.uniform(-1.3, 1.3, size=(K, k)),
                       "u": rng.normal(size=(K, 3)) * 0.008})
    return model, model.join(blocks)


@pytest.mark.parametrize("name", sorted(TERMS))
def test_synthesis_term_jacobians(name):
    for seed in range(3):
        model, x = random_problem(seed)
        term = TERMS[name]()

        def fun(z):
            res = term.evaluate(SynthesisState(model, z), True)
            return res.r, res.jacobian(model.n)

        r, J = fun(x)
        assert r.size > 0
        err = check_jacobian(fun, x, h=1e-7, scale=np.ones_like(x))
        assert err <= 1e-5, f"{name}, seed {seed}: {err:.2e}"


def test_recovers_a_finger_that_can_track_the_targets():
    """Targets made by a known 3-joint finger are tracked within 0.1 mm."""
    rng = np.random.default_rng(5)
    K = 6
    from stages.lib.hands.morphology import Finger

    true = Finger("t", [0.02, 0.0, 0.0], so3.from_axis_angle(np.array([0, 1.0, 0]), -np.pi / 2),
                  [[0, 0, 1.0], [0, -1.0, 0], [0, -1.0, 0]], [0.03, 0.05, 0.04], -1.5, 1.5, 0.5)
    q_true = rng.uniform(-0.8, 0.8, size=(K, 3))
    u_true = np.tile([0.008, 0.0, 0.0], (K, 1))
    targets = tip_point(finger_fk(true, q_true), u_true)[:, None, :]
    spec = FingerSpec("t", 3, true.base_quat, true.q_min, true.q_max, true.tau_max, 0.006, 0.008)
    model = SynthesisModel([spec], np.arange(K) * 0.5, targets, np.ones((K, 1)), l_min=0.02,
                           palm_radius=0.05, eps=0.005)
    cost = CostSum()
    for name, w in (("eeTarget", 1e4), ("fingerContactDistSurface", 1e3),
                    ("fingerLengthRegularization", 1e-3), ("fingerMinLengthCost", 1.0),
                    ("jointLimits", 1.0), ("fingerPositions", 1.0), ("axisNorm", 1e-2)):
        cost.add(TERMS[name](), w)
    start = [{"b": [0.0, 0.0, 0.0], "a": true.axes + rng.normal(size=(3, 3)) * 0.2,
              "l": [0.04, 0.04, 0.04], "q": np.zeros((K, 3)), "u": u_true}]
    x0 = model.join(start)
    res = levenberg_marquardt(lambda z, jac: cost.evaluate(SynthesisState(model, z), model.n,
                                                           jac), x0, max_iterations=300)
    s = SynthesisState(model, res.x)
    err = np.linalg.norm(s.p[0] - targets[:, 0], axis=1)
    assert err.max() < 1e-4, err


def test_collision_term_jacobian_and_sign():
    from stages.lib.hands import collision as col
    from stages.lib.mechanism.collision_term import Collision, Obstacle

    model, x = random_problem(7, K=3)
    model.eps = 0.01
    K = model.K
    ball = Obstacle("object", col.sphere(0.03), np.broadcast_to(np.eye(3), (K, 3, 3)),
                    np.tile([0.02, 0.0, 0.03], (K, 1)))
    table = Obstacle("table", col.halfspace([0, 0, 1], -0.02),
                     np.broadcast_to(np.eye(3), (K, 3, 3)), np.zeros((K, 3)))
    term = Collision([ball, table])

    def fun(z):
        res = term.evaluate(SynthesisState(model, z), True)
        return res.r, res.jacobian(model.n)

    r, J = fun(x)
    assert r.size > 0 and np.any(r > 0)  # something touches
    # witness points move with their links: compare with central differences where the
    # pairs are smooth (the nearest features do not switch within the step)
    err = check_jacobian(fun, x, h=1e-7, scale=np.ones_like(x))
    assert err <= 1e-4, err


def test_collision_broad_phase_leaves_out_only_pairs_beyond_eps(monkeypatch):
    """The broad phase (bounding spheres over all keyframes at once, the table's plane) must
    drop only pairs whose penalty is zero: with it switched off, every pair goes to coal,
    and the residuals and Jacobian are the same."""
    from stages.lib.hands import collision as col
    from stages.lib.mechanism.collision_term import Collision, Obstacle

    def term_value(model, x, broad: bool):
        K = model.K
        eye = np.broadcast_to(np.eye(3), (K, 3, 3))
        ball = Obstacle("object", col.sphere(0.03), eye, np.tile([0.02, 0.0, 0.03], (K, 1)),
                        radius=0.03 if broad else None)
        table = Obstacle("table", col.halfspace([0, 0, 1], -0.02), eye, np.zeros((K, 3)),
                         plane=(np.array([0.0, 0.0, 1.0]), -0.02) if broad else None)
        res = Collision([ball, table]).evaluate(SynthesisState(model, x), True)
        return res.r, res.jacobian(model.n).toarray()

    bodies = col.chain_bodies
    for seed in (7, 8, 9):
        model, x = random_problem(seed, K=4)
        model.eps = 0.01
        r, J = term_value(model, x, True)
        with monkeypatch.context() as mp:
            mp.setattr(col, "chain_bodies",
                       lambda *a: [setattr(b, "radius", 1e3) or b for b in bodies(*a)])
            r_all, J_all = term_value(model, x, False)
        assert np.any(r > 0) and np.any(r_all == 0)
        assert np.array_equal(r, r_all) and np.array_equal(J, J_all)
