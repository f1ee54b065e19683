"""The grasp preload of the object impedance controller: how hard each connecting spring
squeezes, frame by frame, so that the fingertip forces meet the friction constraints (Wimböck
et al. choose the springs' rest lengths by hand for this; here they follow from a small
second-order cone programme).

A fingertip i in contact pushes the object with its spring's tension f_i towards the virtual
object's centre (-u_i) plus its share w_i of the object's weight (the controller carries the
weight in equal shares over the fingers in contact). With n_i the object's inward surface
normal at the contact, the force c_i = -f_i u_i + w_i must lie in the friction cone narrowed
by a margin: |c_i - (c_i . n_i) n_i| <= margin * mu * (c_i . n_i). The programme finds the
smallest total tension with every f_i >= f_min, and the tensions balanced (sum f_i u_i = 0),
so that the squeeze does not push the object off its path. Fingers not in contact carry no
tension. If no balanced squeeze meets the cones, the balance is dropped; if none at all does,
the frame gets f_min on its contacts and is reported as infeasible.
"""
from __future__ import annotations

import numpy as np


class Preload:
    """The programme for N fingertips, built once (its data are cvxpy parameters) and solved
    per frame."""

    def __init__(self, n: int):
        import cvxpy as cp

        self.n = n
        self.f = cp.Variable(n)
        self.ta = cp.Parameter((n, 3))  # tangential force per unit tension
        self.tw = cp.Parameter((n, 3))  # tangential part of the weight share
        self.na = cp.Parameter(n)  # normal force per unit tension
        self.nw = cp.Parameter(n)  # normal part of the weight share
        self.U = cp.Parameter((3, n))  # the directions u_i (columns)
        self.lo = cp.Parameter(n, nonneg=True)
        self.hi = cp.Parameter(n, nonneg=True)
        cones = [cp.norm(self.ta[i] * self.f[i] + self.tw[i])
                 <= self.na[i] * self.f[i] + self.nw[i] for i in range(n)]
        bounds = [self.f >= self.lo, self.f <= self.hi]
        objective = cp.Minimize(cp.sum(self.f))
        self.balanced = cp.Problem(objective, cones + bounds + [self.U @ self.f == 0])
        self.unbalanced = cp.Problem(objective, cones + bounds)

    def solve(self, u: np.ndarray, n_in: np.ndarray, w: np.ndarray, active: np.ndarray,
              mu: float, f_min: float, f_max: float) -> tuple[np.ndarray, bool]:
        """Tensions (N,) for the directions u (N, 3) from the centre to the tips, inward
        normals n_in (N, 3), weight shares w (N, 3), contacts ``active`` (N,), the narrowed
        friction coefficient mu; and whether a squeeze met the cones."""
        a = -np.asarray(u, float)
        n_in = np.asarray(n_in, float)
        proj = np.eye(3)[None] - n_in[:, :, None] * n_in[:, None, :]
        self.ta.value = np.einsum("nij,nj->ni", proj, a)
        self.tw.value = np.einsum("nij,nj->ni", proj, w)
        self.na.value = mu * np.einsum("ni,ni->n", n_in, a)
        self.nw.value = mu * np.einsum("ni,ni->n", n_in, w)
        self.U.value = np.asarray(u, float).T
        self.lo.value = np.where(active, f_min, 0.0)
        self.hi.value = np.where(active, f_max, 0.0)
        for prob in (self.balanced, self.unbalanced):
            try:
                prob.solve(solver="CLARABEL")
            except Exception:  # a numerically failed solve counts as infeasible
                continue
            if prob.status in ("optimal", "optimal_inaccurate") and self.f.value is not None:
                return np.clip(np.asarray(self.f.value, float), self.lo.value,
                               self.hi.value), True
        return np.where(active, f_min, 0.0), False
