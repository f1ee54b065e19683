"""The Levenberg-Marquardt solver: its two factorisation orders reach the same minimum, and
the stall rule stops a slow tail, and a step too long raises the damping before it is
shortened."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from stages.lib.optimisation.solver import band_solve, levenberg_marquardt, lower_band


def chain_problem(T: int = 60):
    """A smooth trajectory x_t (2 per frame) pulled towards a curve, with a nonlinear
    length term: banded normal equations, like the whole-hand problem's."""
    t = np.linspace(0.0, 1.0, T)
    target = np.stack([np.cos(3 * t), np.sin(2 * t)], axis=1).ravel()
    n = 2 * T

    def evaluate(x, jac):
        X = x.reshape(T, 2)
        d = X[1:] - X[:-1]
        r_fit = x - target
        r_len = 10.0 * (np.sum(d**2, axis=1) - 1e-3)
        r = np.concatenate([r_fit, r_len])
        if not jac:
            return r, None, {}
        rows, cols, vals = [np.arange(n)], [np.arange(n)], [np.ones(n)]
        k = np.arange(T - 1)
        for a in range(2):
            rows += [n + k, n + k]
            cols += [2 * (k + 1) + a, 2 * k + a]
            vals += [20.0 * d[:, a], -20.0 * d[:, a]]
        J = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(len(r), n))
        return r, J, {}

    return evaluate, np.zeros(n)


def test_band_ordering_reaches_the_colamd_minimum():
    evaluate, x0 = chain_problem()
    a = levenberg_marquardt(evaluate, x0, max_iterations=200, ordering="colamd")
    b = levenberg_marquardt(evaluate, x0, max_iterations=200, ordering="band")
    assert a.converged and b.converged
    assert abs(a.cost - b.cost) <= 1e-9 * max(a.cost, 1.0)
    assert np.allclose(a.x, b.x, atol=1e-7)


def test_band_solve_matches_a_dense_solve():
    rng = np.random.default_rng(3)
    n, w = 40, 3
    B = sp.random(n, n, density=0.3, random_state=4, format="csr")
    B = sp.triu(sp.tril(B, w), -w)  # a band of half width 3
    H = (B.T @ B).tocsc()
    # duplicate entries in the sparse storage are summed, as the sparse matrix means them
    H = (H + sp.csc_matrix((np.ones(1), ([0], [0])), shape=(n, n))).tocsc()
    band = lower_band(H)
    assert band is not None and band.shape[0] <= 2 * w + 1
    damping = rng.uniform(0.1, 1.0, n)
    rhs = rng.normal(size=n)
    x = band_solve(band, damping, rhs)
    assert np.allclose((H.toarray() + np.diag(damping)) @ x, rhs, atol=1e-9)
    assert np.array_equal(lower_band(H), band)  # the solve does not change the band


def test_band_solve_reports_an_indefinite_matrix_and_a_wide_band_is_declined():
    H = sp.csc_matrix(np.array([[1.0, 2.0], [2.0, 1.0]]))
    ab = lower_band(sp.csc_matrix(np.eye(8)))
    assert ab is not None and ab.shape == (1, 8)
    assert lower_band(H) is None  # half width 1 of size 2: no band worth the name
    dense = np.zeros((2, 2))
    dense[0] = [1.0, 1.0]
    dense[1, 0] = 2.0
    assert np.all(np.isnan(band_solve(dense, np.zeros(2), np.ones(2))))


def test_unknown_ordering_is_refused():
    evaluate, x0 = chain_problem(5)
    with pytest.raises(ValueError, match="ordering"):
        levenberg_marquardt(evaluate, x0, ordering="amd")


def test_stall_rule_stops_the_tail_near_the_minimum():
    evaluate, x0 = chain_problem()
    full = levenberg_marquardt(evaluate, x0, max_iterations=200, ftol=0.0, gtol=0.0)
    stalled = levenberg_marquardt(evaluate, x0, max_iterations=200, ftol=0.0, gtol=0.0,
                                  stall_window=3, stall_tol=1e-3)
    assert stalled.status == "stalled"
    assert stalled.iterations < full.iterations
    # over its last window the cost fell by less than the tolerance
    h = stalled.history
    assert h[-4] - h[-1] < 1e-3 * h[-4]
    assert stalled.cost <= full.cost * (1 + 1e-2)


def test_cost_sum_jacobian_is_the_weighted_stack_of_its_terms():
    """CostSum builds one sparse matrix from every term's triplets: duplicates summed within a
    term, each term's rows scaled by sqrt(weight), terms stacked in order."""
    from stages.lib.optimisation.cost import CostSum, Residual

    r = np.random.default_rng(4)
    n = 7

    class Term:
        def __init__(self, name, m, nnz):
            self.name = name
            self.res = Residual(r.normal(size=m), r.integers(0, m, nnz), r.integers(0, n, nnz),
                                r.normal(size=nnz))

        def evaluate(self, state, jac):
            return self.res

    terms = [Term("a", 4, 30), Term("off", 2, 3), Term("b", 3, 20), Term("empty", 0, 0)]
    cost = CostSum()
    for t, w in zip(terms, [2.0, 0.0, 0.5, 1.0]):
        cost.add(t, w)
    res, J, costs = cost.evaluate(None, n)
    on = [terms[0], terms[2], terms[3]]
    expect = sp.vstack([np.sqrt(cost.weights[t.name]) * t.res.jacobian(n) for t in on])
    assert J.shape == expect.shape == (7, n)
    assert np.array_equal(J.toarray(), expect.toarray())
    assert np.array_equal(res, np.concatenate([np.sqrt(cost.weights[t.name]) * t.res.r
                                               for t in on]))
    assert set(costs) == {"a", "b", "empty"}
    assert costs["a"] == pytest.approx(2.0 * terms[0].res.r @ terms[0].res.r)
    _, J0, _ = cost.evaluate(None, n, jac=False)
    assert J0 is None


def test_no_step_is_longer_than_max_step_in_scaled_variables():
    """A target 100 scales away: the damping is raised, then the step is shortened, and the
    solver walks there in steps of at most max_step times the scale."""
    def evaluate(x, jac):
        r = x - 100.0
        return r, (sp.identity(1, format="csr") if jac else None), {}

    steps: list[float] = []
    res = levenberg_marquardt(evaluate, np.zeros(1), max_iterations=400, x_scale=np.ones(1),
                              max_step=0.5, callback=lambda it, f, c, s, lam: steps.append(s))
    assert max(steps) <= 0.5 + 1e-12
    assert res.x[0] == pytest.approx(100.0, abs=1e-6)


def test_a_long_step_raises_the_damping_before_it_is_shortened(monkeypatch):
    """On the floating problem (egg_rotate, profile=ci, its final weights, from the stage's
    initial guess), shortening the Gauss-Newton step along its own direction stalls; raising
    the damping first, as a trust region does, gets much further in the same iterations."""
    from omegaconf import OmegaConf

    import stages.lib.optimisation.solver as solver
    from pipeline.app import compose_config
    from stages.lib.floating_model.build import bounds, build_model, variable_scale
    from stages.lib.floating_model.problem import FloatingState
    from stages.floating.solve import initial_guess, make_cost
    from stages.lib.tasks.model import ObjectModel
    from stages.lib.tasks.motion import expand

    cfg = OmegaConf.to_container(compose_config(["task=egg_rotate", "profile=ci"]),
                                 resolve=True)
    task, params = cfg["task"], cfg["stage"]["floating"]
    path = expand(task, cfg["profile"]["motion"]["dt_scale"])
    goals = {**path.arrays(), "goal_acc": path.acceleration()}
    model = build_model(task, ObjectModel.from_config(cfg["object"]), goals, params)
    x0 = initial_guess(model, goals, np.asarray(task["contacts"], float).reshape(-1, 3),
                       np.zeros((0, 3)), params["squeeze"])
    # egg_rotate's problem without keepContact, whose long first steps the rule was made for
    cost = make_cost(model, {**params["weights"], "keepContact": 0.0}, 1.0)
    lo, hi = bounds(model)

    def solve():
        return solver.levenberg_marquardt(
            lambda z, jac: cost.evaluate(FloatingState(model, z), model.layout.n, jac), x0,
            lo, hi, max_iterations=150, x_scale=variable_scale(model),
            max_step=params["solver"]["max_step"],
            curvature_floor=params["solver"]["curvature_floor"])

    raised = solve()
    monkeypatch.setattr(solver, "LONG_STEP_RAISES", 0)
    shortened = solve()
    assert raised.cost < shortened.cost / 3


def test_block_triplets_place_each_block_at_its_corner():
    from stages.lib.optimisation.cost import block_triplets

    rng = np.random.default_rng(0)
    blocks = rng.normal(size=(4, 2, 3))
    row0, col0 = np.array([0, 2, 4, 6]), np.array([5, 0, 2, 5])
    r, c, v = block_triplets(row0, col0, blocks)
    dense = sp.coo_matrix((v, (r, c)), shape=(8, 8)).toarray()
    expect = np.zeros((8, 8))
    for b in range(4):
        expect[row0[b]:row0[b] + 2, col0[b]:col0[b] + 3] += blocks[b]
    assert np.array_equal(dense, expect)
