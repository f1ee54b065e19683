"""Levenberg-Marquardt on sparse normal equations, with box bounds.

Each iteration solves (J^T J + lambda D) dx = -J^T r with D the diagonal of J^T J (Marquardt
scaling, so the damping is invariant to the units of each variable): by sparse LU in COLAMD
order, or, for problems banded in time, by a banded Cholesky factorisation (LAPACK) in a
reverse Cuthill-McKee order.
Bounds are honoured by projection: variables at a bound whose gradient pushes outward are
held for the iteration, the step is clipped to the box, and a step is accepted only if the
cost falls (Nielsen's damping update).

With ``x_scale`` (a typical magnitude per variable) two safeguards act in scaled variables
x / x_scale: the damping diagonal has a floor (``curvature_floor`` times the mean scaled
curvature), so directions the residuals barely see (a contact sliding along a flat face) are
damped instead of taking huge steps; and no step moves a variable by more than ``max_step``
of its scale, so a linearisation is never trusted across a whole object. A step longer than
that first raises the damping (up to ``LONG_STEP_RAISES`` times, a factor 4 each), as a trust
region would, and is only then shortened: shortening a Gauss-Newton step keeps its direction,
which in an ill-conditioned problem is that of its weakest curvature (the floating problem's
exponential cone penalty, at weight 1, stalled 500 times above its minimum that way).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.sparse.csgraph import reverse_cuthill_mckee


@dataclass
class SolveResult:
    x: np.ndarray
    cost: float
    iterations: int
    converged: bool
    status: str
    history: list[float] = field(default_factory=list)


#: how often a step longer than ``max_step`` raises the damping before it is shortened instead
LONG_STEP_RAISES = 8

#: a banded factorisation is used while the half bandwidth is below this fraction of the size
BAND_FRACTION = 0.25

Evaluate = Callable[[np.ndarray, bool], tuple[np.ndarray, "sp.csr_matrix | None", dict]]


def levenberg_marquardt(evaluate: Evaluate, x0: np.ndarray, lower: np.ndarray | None = None,
                        upper: np.ndarray | None = None, max_iterations: int = 100,
                        ftol: float = 1e-9, gtol: float = 1e-10, lam0: float = 1e-3,
                        callback: Callable[[int, float, dict, float, float], None] | None = None,
                        x_scale: np.ndarray | None = None, max_step: float = 0.5,
                        curvature_floor: float = 1e-4, ordering: str = "colamd",
                        stall_window: int = 0, stall_tol: float = 0.0) -> SolveResult:
    """Minimise ||r(x)||^2. ``evaluate(x, jac)`` returns (r, J, per-term costs).

    ``ordering`` is the elimination order of the sparse factorisation: "colamd" (SuperLU's
    column ordering, for normal equations with variables shared by every frame) or "band"
    (reverse Cuthill-McKee, once per iteration for all its damping trials, then a banded
    Cholesky factorisation: for variables that are blocks over time, whose normal equations
    are banded; a quarter of the time of LU in COLAMD order on the whole-hand problem).

    With ``stall_window`` > 0 the solve also stops (status "stalled") once the cost has
    fallen by less than ``stall_tol`` (relative) over the last ``stall_window`` accepted
    steps: the tail of a long solve whose steps each still pass ``ftol``."""
    if ordering not in ("colamd", "band"):
        raise ValueError(f"ordering: allowed colamd, band (got {ordering!r})")
    n = len(x0)
    lo = np.full(n, -np.inf) if lower is None else lower
    hi = np.full(n, np.inf) if upper is None else upper
    x = np.clip(x0, lo, hi)
    r, J, costs = evaluate(x, True)
    f = float(r @ r)
    lam, nu = lam0, 2.0
    history = [f]
    status, converged = "max_iterations", False
    it = 0
    for it in range(1, max_iterations + 1):
        g = J.T @ r
        free = ~(((x <= lo) & (g > 0)) | ((x >= hi) & (g < 0)))
        if np.max(np.abs(g[free]), initial=0.0) <= gtol * max(1.0, f):
            status, converged = "gradient", True
            break
        H = (J.T @ J).tocsc()
        d = H.diagonal()
        if x_scale is not None:
            scaled = d * x_scale**2
            d = np.maximum(d, curvature_floor * max(scaled.mean(), 1e-300) / x_scale**2)
        d = np.maximum(d, 1e-12 * max(d.max(initial=0.0), 1e-300))
        idx = np.flatnonzero(free)
        Hf = H[idx][:, idx]
        band = None
        if ordering == "band":
            perm = reverse_cuthill_mckee(Hf.tocsr(), symmetric_mode=True)
            Hp, permc = Hf[perm][:, perm].tocsc(), "NATURAL"
            band = lower_band(Hp)
        else:
            perm = np.arange(len(idx))
            Hp, permc = Hf, "COLAMD"
        dp = d[idx][perm]
        gp = g[idx][perm]
        accepted = False
        for tries in range(30):
            step_f = np.empty(len(idx))
            if band is not None:
                step_f[perm] = band_solve(band, lam * dp, -gp)
            else:
                A = Hp + sp.diags(lam * dp, format="csc")
                try:
                    # symmetric positive definite: no pivoting away from the diagonal
                    step_f[perm] = spla.splu(A, permc_spec=permc, diag_pivot_thresh=0.0,
                                             options={"SymmetricMode": True}).solve(-gp)
                except RuntimeError:
                    step_f[:] = np.nan
            if not np.all(np.isfinite(step_f)):
                lam *= nu
                nu *= 2
                continue
            step = np.zeros(n)
            step[idx] = step_f
            if x_scale is not None:
                big = np.max(np.abs(step) / x_scale)
                if big > max_step:
                    if tries < LONG_STEP_RAISES:
                        # a trust region: more damping turns the step towards the gradient
                        lam *= 4.0
                        continue
                    step *= max_step / big
            x_new = np.clip(x + step, lo, hi)
            dx = x_new - x
            r_new, J_new, costs_new = evaluate(x_new, True)
            f_new = float(r_new @ r_new)
            # predicted decrease of the linear model for the step actually taken
            Jdx = J @ dx
            pred = f - float((r + Jdx) @ (r + Jdx))
            if f_new < f and np.isfinite(f_new):
                rho = (f - f_new) / pred if pred > 0 else 0.0
                lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
                nu = 2.0
                accepted = True
                break
            lam *= nu
            nu *= 2.0
        if not accepted:
            status, converged = "no_decrease", True  # a local minimum at this damping
            break
        rel = (f - f_new) / max(f, 1e-300)
        step_norm = float(np.linalg.norm(dx))
        x, r, J, costs, f = x_new, r_new, J_new, costs_new, f_new
        history.append(f)
        if callback is not None:
            callback(it, f, costs, step_norm, lam)
        if rel < ftol:
            status, converged = "ftol", True
            break
        if stall_window and len(history) > stall_window:
            past = history[-1 - stall_window]
            if past - f < stall_tol * past:
                status, converged = "stalled", True
                break
    return SolveResult(x, f, it, converged, status, history)


def lower_band(H: sp.spmatrix) -> np.ndarray | None:
    """The lower band of the symmetric ``H`` in LAPACK's storage (row k holds the k-th
    subdiagonal), or None when the band is too wide for a banded factorisation to pay."""
    c = H.tocoo()
    low = c.row >= c.col
    rows, cols = c.row[low], c.col[low]
    width = int(np.max(rows - cols, initial=0))
    if width >= BAND_FRACTION * H.shape[0]:
        return None
    ab = np.zeros((width + 1, H.shape[0]))
    np.add.at(ab, (rows - cols, cols), c.data[low])
    return ab


def band_solve(band: np.ndarray, damping: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve (H + diag(damping)) x = rhs for H in ``lower_band`` storage, by banded Cholesky;
    NaN when the damped matrix is not positive definite (the caller raises the damping)."""
    ab = band.copy()
    ab[0] += damping
    try:
        chol = sla.cholesky_banded(ab, lower=True, check_finite=False)
    except np.linalg.LinAlgError:
        return np.full(len(rhs), np.nan)
    return sla.cho_solve_banded((chol, True), rhs, check_finite=False)
