"""Residual terms, their weighted sum, and the finite-difference Jacobian check."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping, Protocol

import numpy as np
import scipy.sparse as sp


@dataclass
class Residual:
    """r (m,) and its Jacobian as COO triplets (rows, cols, vals) over the full variable."""

    r: np.ndarray
    rows: np.ndarray | None = None
    cols: np.ndarray | None = None
    vals: np.ndarray | None = None

    def jacobian(self, n: int) -> sp.csr_matrix:
        assert self.rows is not None and self.cols is not None and self.vals is not None
        return sp.csr_matrix((self.vals.ravel(), (self.rows.ravel(), self.cols.ravel())),
                             shape=(len(self.r), n))


class Term(Protocol):
    """A residual model: ``evaluate(state, jac) -> Residual`` on a shared state."""

    name: str

    def evaluate(self, state: Any, jac: bool) -> Residual: ...


def block_triplets(row0: np.ndarray, col0: np.ndarray, blocks: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """COO triplets of dense blocks: blocks (B, a, b) placed at (row0[B], col0[B])."""
    B, a, b = blocks.shape
    # filled in place: three times faster than broadcast_to on the small blocks of a term
    rows = np.empty((B, a, b), dtype=np.int64)
    rows[...] = (row0[:, None] + np.arange(a))[:, :, None]
    cols = np.empty((B, a, b), dtype=np.int64)
    cols[...] = (col0[:, None] + np.arange(b))[:, None, :]
    return rows.ravel(), cols.ravel(), blocks.ravel()


class TripletBuilder:
    """Collects Jacobian blocks of one term."""

    def __init__(self) -> None:
        self.rows: list[np.ndarray] = []
        self.cols: list[np.ndarray] = []
        self.vals: list[np.ndarray] = []

    def add(self, row0: np.ndarray, col0: np.ndarray, blocks: np.ndarray) -> None:
        """Blocks (B, a, b) at rows row0[B].. and cols col0[B]..; a block may be (B, a)
        for b = 1 or (B,) for a scalar."""
        blocks = np.asarray(blocks, dtype=float)
        if blocks.ndim == 1:
            blocks = blocks[:, None, None]
        elif blocks.ndim == 2:
            blocks = blocks[:, :, None]
        r, c, v = block_triplets(np.asarray(row0).ravel(), np.asarray(col0).ravel(),
                                 blocks.reshape(-1, *blocks.shape[-2:]))
        self.rows.append(r)
        self.cols.append(c)
        self.vals.append(v)

    def residual(self, r: np.ndarray) -> Residual:
        if not self.rows:
            e = np.zeros(0, dtype=np.int64)
            return Residual(r, e, e, np.zeros(0))
        return Residual(r, np.concatenate(self.rows), np.concatenate(self.cols),
                        np.concatenate(self.vals))


@dataclass
class CostSum:
    """Named, weighted residual terms: cost = sum_i w_i ||r_i||^2."""

    terms: dict[str, Term] = field(default_factory=dict)
    weights: dict[str, float] = field(default_factory=dict)

    def add(self, term: Term, weight: float) -> None:
        self.terms[term.name] = term
        self.weights[term.name] = float(weight)

    def active(self) -> list[str]:
        return [n for n in self.terms if self.weights.get(n, 0.0) > 0.0]

    def evaluate(self, state: Any, n: int, jac: bool = True
                 ) -> tuple[np.ndarray, sp.csr_matrix | None, dict[str, float]]:
        """Stacked sqrt(w) r, its Jacobian, and the cost of each term.

        The terms' triplets go into one sparse matrix, built once: duplicates are summed row by
        row, as they would be term by term, and each row is then scaled by its term's sqrt(w).
        """
        rs, costs = [], {}
        rows, cols, vals, scales = [], [], [], []
        m = 0
        for name in self.active():
            w = self.weights[name]
            res = self.terms[name].evaluate(state, jac)
            s = np.sqrt(w)
            rs.append(s * res.r)
            costs[name] = float(w * res.r @ res.r)
            if jac:
                assert res.rows is not None and res.cols is not None and res.vals is not None
                rows.append(res.rows.ravel() + m)
                cols.append(res.cols.ravel())
                vals.append(res.vals.ravel())
                scales.append(np.full(len(res.r), s))
            m += len(res.r)
        r = np.concatenate(rs) if rs else np.zeros(0)
        if not jac:
            return r, None, costs
        if not rs:
            return r, sp.csr_matrix((0, n)), costs
        J = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(m, n))
        J.data *= np.repeat(np.concatenate(scales), np.diff(J.indptr))
        return r, J, costs


def check_weights(weights: Mapping[str, float], names: Iterable[str]) -> None:
    """Refuse a weight for a term the cost does not have. Costs read each term's weight with a
    default of 0 (a term left out is switched off), so a misspelt or renamed term would
    otherwise be switched off without a word."""
    names = list(names)
    unknown = [k for k in weights if k not in names]
    if unknown:
        raise ValueError(f"unknown term weight{'s' if len(unknown) > 1 else ''} "
                         + ", ".join(map(repr, unknown)) + "; allowed: " + ", ".join(names))


def check_jacobian(fun: Callable[[np.ndarray], tuple[np.ndarray, sp.spmatrix]],
                   x: np.ndarray, h: float = 1e-7, scale: np.ndarray | None = None,
                   residual: Callable[[np.ndarray], np.ndarray] | None = None) -> float:
    """Largest relative error between the analytic Jacobian and central differences:
    max |J - J_fd| / max(|J_fd|_max, tiny), column by column over every variable. The
    differences evaluate ``residual`` (the residual alone, cheaper) where it is given."""
    r0, J = fun(x)
    res = residual or (lambda z: fun(z)[0])
    J = np.asarray(J.todense()) if sp.issparse(J) else np.asarray(J)
    fd = np.zeros_like(J)
    steps = h * (scale if scale is not None else np.maximum(1.0, np.abs(x)))
    for i in range(len(x)):
        e = np.zeros_like(x)
        e[i] = steps[i]
        fd[:, i] = (res(x + e) - res(x - e)) / (2 * steps[i])
    denom = max(np.abs(fd).max(), np.abs(J).max(), 1e-300)
    return float(np.abs(J - fd).max() / denom)
