"""The Levenberg-Marquardt solver: its two factorisation orders reach the same minimum, and
the stall rule stops a slow tail."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from stages.optim.solver import levenberg_marquardt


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
    from stages.optim.cost import CostSum, Residual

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
