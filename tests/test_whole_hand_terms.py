"""Whole-hand terms: every Jacobian against central finite differences at random states."""
from __future__ import annotations

import numpy as np
import pytest

from stages.lib.geometry import so3
from stages.lib.geometry.shapes import Box, Sphere
from stages.lib.hands.morphology import Finger, Hand, random_hand
from stages.lib.optimisation.cost import check_jacobian
from stages.lib.whole_hand_model.collision_term import Collision, FixedBody
from stages.lib.whole_hand_model.problem import WholeHandModel, WholeHandState
from stages.lib.whole_hand_model.terms import HAND_TERMS, floating_terms
from tests.test_floating_terms import random_model


def coupled_hand(rng) -> Hand:
    """A random hand whose second finger has two joints driven by one coordinate."""
    hand = random_hand(rng, 2, dofs=[3, 3])
    f = hand.fingers[1]
    coupled = Finger(f.name, f.base_pos, f.base_quat, f.axes, f.lengths, f.q_min[:2],
                     f.q_max[:2], f.tau_max[:2], f.link_radius, f.tip_radius,
                     source=[0, 1, 1], ratio=[1.0, 1.0, 0.7])
    return Hand("coupled", [hand.fingers[0], coupled])


def random_problem(seed: int, shape=None, coupled: bool = False):
    rng = np.random.default_rng(seed)
    shape = shape or Sphere(0.04)
    fm, xf = random_model(shape, seed, T=5, n_hand=2, n_env=1)
    hand = coupled_hand(rng) if coupled else random_hand(rng, 2, dofs=[3, 2])
    # held contact invariants; kept off 0 so that the floating terms' sqrt(max(c, 0) + eta)
    # is differentiable both ways for the finite differences
    c = np.where(rng.uniform(size=(fm.T, fm.N)) > 0.4, 0.95, 0.05)
    c[:, 0] = 1.0
    L = fm.layout
    v = L.split(xf)
    xf = L.join(v["p"], v["delta"], v["f"], v["r"], c)
    model = WholeHandModel(fm, hand, so3.to_matrix(so3.normalize(rng.normal(size=4))),
                           rng.normal(size=3) * 0.02, np.array([0, 1]), c, eps=0.01, lam=0.01)
    q = rng.uniform(-1.5, 1.5, size=(fm.T, hand.nq))
    u = rng.normal(size=(fm.T, 2, 3)) * 0.008
    return model, model.join(xf, q, u)


def object_among_fingers(model, x, drift: float = 0.0):
    """x with the object's world position near the hand's links (moving ``drift`` m per
    frame along x, y and z), and that position at the first frame."""
    s = WholeHandState(model, x)
    L = model.floating.layout
    x = x.copy()
    centre = model.base_R @ s.chains[0].o[:, 1].mean(axis=0) + model.base_p
    for t in range(model.T):
        x[L.P(t):L.P(t) + 3] = centre + drift * t
    return x, centre


def _fun(term, model):
    def fun(z):
        res = term.evaluate(WholeHandState(model, z), True)
        return res.r, res.jacobian(model.n)
    return fun


#: terms whose residual is nonzero at the random states (fast joints, contacts behind the
#: tip's equator, slipping contacts): their derivatives are checked where they act
ACTIVE_AT_RANDOM = ("jointVelocityLimits", "jointAccelerationLimits", "fingertipFront",
                    "noSlip", "jointLimits")


def _res(term, model):
    return lambda z: term.evaluate(WholeHandState(model, z), False).r


@pytest.mark.parametrize("coupled", [False, True], ids=["serial", "coupled"])
@pytest.mark.parametrize("name", sorted(HAND_TERMS))
def test_hand_term_jacobians(name, coupled):
    for seed in range(3):
        model, x = random_problem(seed, coupled=coupled)
        term = HAND_TERMS[name]()
        fun = _fun(term, model)
        r, J = fun(x)
        assert r.size > 0 and J.shape == (r.size, model.n)
        if name == "jointLimits":  # put some joints beyond their limits
            x = x.copy()
            x[model.Q(0):model.Q(0) + model.nq] = 1.1 * model.hand.q_max
        if name in ACTIVE_AT_RANDOM:  # the random state violates what these penalise
            assert np.abs(fun(x)[0]).max() > 0, name
        err = check_jacobian(fun, x, h=1e-7, scale=np.ones_like(x),
                             residual=_res(term, model))
        assert err <= 1e-5, f"{name}, seed {seed}: relative error {err:.2e}"


@pytest.mark.parametrize("name", ["linMomentum", "frictionCone", "ci_object"])
def test_floating_terms_on_the_whole_hand_state(name):
    model, x = random_problem(3)
    fun = _fun(floating_terms()[name], model)
    r, J = fun(x)
    assert J.shape == (r.size, model.n)
    assert J[:, model.n_floating:].nnz == 0  # they see only the floating variables
    assert check_jacobian(fun, x, h=1e-7, scale=np.ones_like(x)) <= 1e-5


@pytest.mark.parametrize("substeps", [0, 2], ids=["frames", "between-frames"])
@pytest.mark.parametrize("shape", [Sphere(0.03), Box(np.array([0.03, 0.02, 0.025]))],
                         ids=lambda s: s.kind)
def test_collision_jacobian_includes_the_moving_object(shape, substeps):
    from stages.lib.hands import collision as col

    for seed in range(3):
        model, x = random_problem(10 + seed, shape=shape)
        model.eps = 0.01
        x, _ = object_among_fingers(model, x)
        L = model.floating.layout
        table = FixedBody("table", col.halfspace([0, 0, 1], 0.0), plane=(np.array([0, 0, 1.0]),
                                                                        0.0))
        model.obstacles = [table]
        term = Collision(col.object_geometry(shape), shape.bounding_radius(), substeps)
        fun = _fun(term, model)
        r, J = fun(x)
        assert np.any(r > 0)
        assert J[:, L.P(0):L.D(model.T)].nnz > 0  # the object's pose enters
        err = check_jacobian(fun, x, h=1e-7, scale=np.ones_like(x),
                             residual=_res(term, model))
        assert err <= 1e-4, f"seed {seed}: relative error {err:.2e}"


def test_whole_hand_bounds_are_the_joint_ranges():
    """The joints' stops are hard bounds of the whole-hand problem: every frame's q lies in
    [q_min, q_max] after a solve that starts outside them, the fingertip points are free, and
    the contact invariants are held."""
    from stages.lib.whole_hand_model.solve import bounds, solve

    model, x = random_problem(3)
    hand = model.hand
    lo, hi = bounds(model)
    _, q_lo, u_lo = model.split(lo)
    _, q_hi, u_hi = model.split(hi)
    assert np.array_equal(q_lo, np.tile(hand.q_min, (model.T, 1)))
    assert np.array_equal(q_hi, np.tile(hand.q_max, (model.T, 1)))
    assert np.all(np.isinf(u_lo)) and np.all(np.isinf(u_hi))
    xf, q, u = model.split(x)
    q = q.copy()
    q[2] = hand.q_max + 0.3  # a frame past every stop
    weights = {name: 0.0 for name in HAND_TERMS}
    weights.update(jointAcceleration=1.0, jointLimits=0.0)
    params = {"weights": weights, "substeps": 0,
              "solver": {"ftol": 1e-12, "gtol": 1e-12, "max_step": 1.0,
                         "curvature_floor": 1e-9}}
    res = solve(model, model.join(xf, q, u), params, 5)
    _, q_out, _ = model.split(res.x)
    assert np.all(q_out >= hand.q_min - 1e-12) and np.all(q_out <= hand.q_max + 1e-12)


@pytest.mark.parametrize("shape", [Sphere(0.03), Box(np.array([0.03, 0.02, 0.025]))],
                         ids=lambda s: s.kind)
def test_collision_residuals_are_coal_penetrations(shape):
    """At the frames, the term's nonzero residuals are sqrt(g(pen)) of coal's penetrations of
    every pair it covers: bodies of different fingers, each body with the object and the
    table, and each body not starting on the palm with the palm."""
    from stages.lib.geometry.penalty import sqrt_g
    from stages.lib.hands import collision as col
    from stages.lib.whole_hand_model.solve import fixed_bodies

    model, x = random_problem(21, shape=shape)
    model.eps = 0.01
    x, centre = object_among_fingers(model, x, drift=0.01)
    model.obstacles = fixed_bodies(model.base_R, model.base_p, {"height": centre[2] - 0.02})
    term = Collision(col.object_geometry(shape), shape.bounding_radius(), 0)
    got = term.evaluate(WholeHandState(model, x), False).r
    s = WholeHandState(model, x)
    geom = col.object_geometry(shape)
    pens = []
    for t in range(model.T):
        bodies = col.hand_bodies(model.hand, s.q[t])
        T_obj = col.transform(model.base_R.T @ s.floating.Rm[t],
                              model.base_R.T @ (s.floating.p[t] - model.base_p))
        eye = col.transform(np.eye(3), np.zeros(3))
        tf = [col.transform(b.R, b.p) for b in bodies]
        for a, A in enumerate(bodies):
            pens.append(col.query(A.geom, tf[a], geom, T_obj).penetration)
            for ob in model.obstacles:
                if ob.name == "palm" and col.starts_on_palm(model.hand.fingers[A.finger],
                                                            A.link):
                    continue
                pens.append(col.query(A.geom, tf[a], ob.geom, eye).penetration)
            for b in range(a + 1, len(bodies)):
                if bodies[b].finger != A.finger:
                    pens.append(col.query(A.geom, tf[a], bodies[b].geom,
                                          tf[b]).penetration)
    ref = sqrt_g(np.array(pens), model.eps)[0]
    assert np.count_nonzero(ref) > 5
    assert np.allclose(np.sort(got[got != 0]), np.sort(ref[ref != 0]), atol=1e-7)
