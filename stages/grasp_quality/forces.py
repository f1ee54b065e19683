"""Optimal grasp forces (002_ab78c5b36627302b.txt, section 3.2, eqs. 3.29-3.39).

002 balances the external wrench with the contact forces (3.29), k = k_p + N lambda (3.30),
and chooses the internal forces lambda that maximise the smallest distance d_i of k to the
constraint planes (3.38-3.39): normal forces into the object (3.31), friction (3.32, as a
pyramid with mu' = mu/sqrt(2), 3.35), joint torques tau_min <= J^T f <= tau_max (3.33) and a
largest normal force (3.34). Here the same programme is solved directly in the forces: maximise
the margin s subject to the balance equalities and every constraint held with margin s, each
constraint row normalised so that its margin is a distance in newtons (the balance carries an
exact L1 penalty on its residual, so frames that cannot be balanced exactly are solved and
named instead of failing):

    exact cone:  |f_t| <= mu f_n - sqrt(1 + mu^2) s        (distance to the cone's surface)
    pyramid:     +-f.t_k <= mu' f_n - sqrt(1 + mu'^2) s,  k = 1, 2   (002's LP)
    normal:      f_n <= f_max - s
    torques:     (tau_min)_j + |J_j| s <= (J^T f)_j <= (tau_max)_j - |J_j| s

The exact cone makes it a second-order cone programme, the pyramid a linear programme.
:class:`GraspForcesModel` states it in cvxpy (parameters, DPP); :class:`GraspForces`, which the
stage uses, writes the same programme in Clarabel's standard form (min q.x, A x + s = b,
s in zero, non-negative and second-order cones) and solves it directly each frame, without
cvxpy's per-solve canonicalisation; the tests hold the two to the same optimum.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stages.lib.geometry.so3 import tangent_basis

BIG = 1e4  # bound on an inactive contact's force (N): 0 when its activity is 0
#: weight of the L1 penalty on the balance residual: exact (the residual is 0) wherever the
#: wrench can be balanced, and the nearest balance where it cannot (a plan balanced only to
#: its tolerance, one contact under the centre of mass)
PENALTY = 1e4


@dataclass
class ForceSolution:
    forces: np.ndarray  # (N, 3) world, on the object
    margin: float  # N; negative: no admissible forces (the largest violation)
    status: str
    residual: np.ndarray  # (6,) wrench left unbalanced (N, N m)


class GraspForcesModel:
    """The per-frame programme for N contacts and (optionally) nq joint-torque rows, in
    cvxpy."""

    def __init__(self, N: int, mu: np.ndarray, f_max: float, nq: int = 0,
                 cone: str = "exact", force_scale: float = 1.0) -> None:
        import cvxpy as cp

        if cone not in ("exact", "pyramid"):
            raise ValueError(f"cone: allowed exact, pyramid (got {cone!r})")
        self.N, self.nq, self.cone = N, nq, cone
        self.scale = float(force_scale)  # forces are solved in units of the task's forces
        self.f = cp.Variable((N, 3))
        self.s = cp.Variable()
        self.G = cp.Parameter((6, 3 * N))
        self.w = cp.Parameter(6)
        self.n = [cp.Parameter(3) for _ in range(N)]
        self.t = [cp.Parameter((2, 3)) for _ in range(N)]
        self.active = cp.Parameter(N, nonneg=True)
        mu = np.asarray(mu, dtype=float)
        fmax = float(f_max) / self.scale
        self.e = cp.Variable(6)
        cons = [self.G @ cp.reshape(self.f, (3 * N,), order="C") + self.e == self.w]
        for i in range(N):
            fi = self.f[i]
            fn = self.n[i] @ fi
            a_s = self.active[i] * self.s
            if cone == "exact":
                cons.append(cp.norm(self.t[i] @ fi) <= mu[i] * fn - np.sqrt(1 + mu[i]**2) * a_s)
            else:
                mp = mu[i] / np.sqrt(2.0)
                c = np.sqrt(1 + mp**2)
                for k in range(2):
                    cons.append(self.t[i][k] @ fi <= mp * fn - c * a_s)
                    cons.append(-(self.t[i][k] @ fi) <= mp * fn - c * a_s)
            cons.append(fn <= fmax - a_s)
            cons.append(cp.norm(fi, "inf") <= BIG * self.active[i])
        if nq:
            self.A = cp.Parameter((nq, 3 * N))  # rows of J^T, normalised
            self.hi = cp.Parameter(nq)
            self.lo = cp.Parameter(nq)
            tau = self.A @ cp.reshape(self.f, (3 * N,), order="C")
            cons += [tau <= self.hi - self.s, tau >= self.lo + self.s]
        self.problem = cp.Problem(cp.Maximize(self.s - PENALTY * cp.norm1(self.e)), cons)

    def solve(self, G: np.ndarray, wrench: np.ndarray, normals: np.ndarray,
              active: np.ndarray, JT: np.ndarray | None = None,
              tau_min: np.ndarray | None = None, tau_max: np.ndarray | None = None
              ) -> ForceSolution:
        """G (6, 3N) maps the forces (world, on the object) to the object's wrench; the
        contacts must supply ``wrench``; normals (N, 3) point into the object; JT (nq, 3N)
        gives the joint torques J^T f."""
        import cvxpy as cp

        sc = self.scale
        self.G.value = G
        self.w.value = wrench / sc
        tb = tangent_basis(normals)
        t1, t2 = tb[..., 0, :], tb[..., 1, :]
        for i in range(self.N):
            self.n[i].value = normals[i]
            self.t[i].value = np.stack([t1[i], t2[i]])
        self.active.value = active.astype(float)
        if self.nq:
            norm = np.linalg.norm(JT, axis=1)
            ok = norm > 1e-12
            k = np.where(ok, 1.0 / np.where(ok, norm, 1.0), 0.0)
            self.A.value = JT * k[:, None]
            self.hi.value = np.where(ok, tau_max * k / sc, BIG)
            self.lo.value = np.where(ok, tau_min * k / sc, -BIG)
        try:
            self.problem.solve(solver=cp.CLARABEL)
        except cp.error.SolverError:
            return ForceSolution(np.zeros((self.N, 3)), -np.inf, "solver_error",
                                 np.full(6, np.inf))
        status = str(self.problem.status)
        if self.f.value is None or status not in ("optimal", "optimal_inaccurate"):
            return ForceSolution(np.zeros((self.N, 3)), -np.inf, status, np.full(6, np.inf))
        f = np.where(active[:, None], self.f.value, 0.0) * sc
        return ForceSolution(f, float(self.s.value) * sc, status, self.e.value * sc)


class GraspForces:
    """The same programme in Clarabel's standard form, assembled in numpy per frame.

    x = (f (3N, in units of the force scale), s, e (6), t (6)); minimise -s + P sum t.
    Rows: G f + e = w (zero cone); t -+ e >= 0, f_max - f_n - a s >= 0, BIG a -+ f >= 0,
    torque rows (non-negative cone); per contact (mu f_n - c a s, t1.f, t2.f) in the
    second-order cone (exact), or the four pyramid planes as non-negative rows.

    The constraint matrix keeps one sparsity pattern (every entry any frame can fill, zeros
    stored), so one Clarabel solver is built on the first frame and later frames only update
    its data: no new KKT structure, symbolic factorisation or allocation per frame.
    """

    def __init__(self, N: int, mu: np.ndarray, f_max: float, nq: int = 0,
                 cone: str = "exact", force_scale: float = 1.0) -> None:
        if cone not in ("exact", "pyramid"):
            raise ValueError(f"cone: allowed exact, pyramid (got {cone!r})")
        self.N, self.nq, self.cone = N, nq, cone
        self.mu = np.asarray(mu, dtype=float)
        self.scale = float(force_scale)
        self.fmax = float(f_max) / self.scale
        self.n = 3 * N + 13
        # the pattern: the matrix assembled from all-ones data (every entry that can be
        # non-zero), in the column-major order of a CSC matrix
        one = np.ones((N, 3))
        mask, _ = self._assemble(np.ones((6, 3 * N)), np.zeros(6), one, one, one,
                                 np.ones(N), np.ones((nq, 3 * N)), np.ones(nq), np.ones(nq))
        cols, rows = np.nonzero(mask.T != 0)
        self._rows, self._cols = rows, cols
        self._indptr = np.concatenate([[0], np.cumsum(np.bincount(cols, minlength=self.n))])
        self._solver = None

    def _assemble(self, G, w, normals, t1, t2, a, Ah, hi, lo):
        """Dense A and b of the standard form (rows: zero cone, non-negative, cones)."""
        N, nq = self.N, self.nq
        nv = self.n
        S, E, Tt = 3 * N, 3 * N + 1, 3 * N + 7  # columns of s, e, t
        soc = self.cone == "exact"
        m = 6 + 12 + 7 * N + 2 * nq + (3 if soc else 4) * N
        A = np.zeros((m, nv))
        b = np.zeros(m)
        # zero cone: G f + e = w
        A[:6, :3 * N] = G
        A[:6, E:E + 6] = np.eye(6)
        b[:6] = w
        # non-negative rows, as A x <= b: t -+ e >= 0
        A[6:12, E:E + 6], A[6:12, Tt:Tt + 6] = np.eye(6), -np.eye(6)
        A[12:18, E:E + 6], A[12:18, Tt:Tt + 6] = -np.eye(6), -np.eye(6)
        r0 = 18
        for i in range(N):
            A[r0 + i, 3 * i:3 * i + 3] = normals[i]
            A[r0 + i, S] = a[i]
            b[r0 + i] = self.fmax
            r = r0 + N + 6 * i
            A[r:r + 3, 3 * i:3 * i + 3] = np.eye(3)
            A[r + 3:r + 6, 3 * i:3 * i + 3] = -np.eye(3)
            b[r:r + 6] = BIG * a[i]
        r0 += 7 * N
        if nq:
            A[r0:r0 + nq, :3 * N], A[r0:r0 + nq, S] = Ah, 1.0
            A[r0 + nq:r0 + 2 * nq, :3 * N], A[r0 + nq:r0 + 2 * nq, S] = -Ah, 1.0
            b[r0:r0 + nq], b[r0 + nq:r0 + 2 * nq] = hi, -lo
            r0 += 2 * nq
        if not soc:
            for i in range(N):
                mp = self.mu[i] / np.sqrt(2.0)
                c = np.sqrt(1.0 + mp**2)
                for k, tk in enumerate((t1[i], -t1[i], t2[i], -t2[i])):
                    A[r0 + 4 * i + k, 3 * i:3 * i + 3] = tk - mp * normals[i]
                    A[r0 + 4 * i + k, S] = c * a[i]
        else:
            for i in range(N):
                A[r0 + 3 * i, 3 * i:3 * i + 3] = -self.mu[i] * normals[i]
                A[r0 + 3 * i, S] = np.sqrt(1.0 + self.mu[i]**2) * a[i]
                A[r0 + 3 * i + 1, 3 * i:3 * i + 3] = -t1[i]
                A[r0 + 3 * i + 2, 3 * i:3 * i + 3] = -t2[i]
        return A, b

    def _cones(self):
        import clarabel

        n_nonneg = 12 + 7 * self.N + 2 * self.nq
        if self.cone == "pyramid":
            return [clarabel.ZeroConeT(6), clarabel.NonnegativeConeT(n_nonneg + 4 * self.N)]
        return ([clarabel.ZeroConeT(6), clarabel.NonnegativeConeT(n_nonneg)]
                + [clarabel.SecondOrderConeT(3)] * self.N)

    def solve(self, G: np.ndarray, wrench: np.ndarray, normals: np.ndarray,
              active: np.ndarray, JT: np.ndarray | None = None,
              tau_min: np.ndarray | None = None, tau_max: np.ndarray | None = None
              ) -> ForceSolution:
        import clarabel
        import scipy.sparse as sp

        N, nq, sc = self.N, self.nq, self.scale
        S, E = 3 * N, 3 * N + 1
        a = active.astype(float)
        tb = tangent_basis(normals)
        t1, t2 = tb[..., 0, :], tb[..., 1, :]
        Ah = hi = lo = None
        if nq:
            norm = np.linalg.norm(JT, axis=1)
            ok = norm > 1e-12
            k = np.where(ok, 1.0 / np.where(ok, norm, 1.0), 0.0)
            Ah = JT * k[:, None]
            hi = np.where(ok, tau_max * k / sc, BIG)
            lo = np.where(ok, tau_min * k / sc, -BIG)
        Ad, b = self._assemble(G, wrench / sc, normals, t1, t2, a, Ah, hi, lo)
        data = Ad[self._rows, self._cols]
        if self._solver is None:
            A = sp.csc_matrix((data, self._rows, self._indptr), shape=Ad.shape)
            q = np.zeros(self.n)
            q[S] = -1.0
            q[3 * N + 7:3 * N + 13] = PENALTY
            settings = clarabel.DefaultSettings()
            settings.verbose = False
            settings.presolve_enable = False  # data updates need the problem as given
            settings.input_sparse_dropzeros = False
            self._solver = clarabel.DefaultSolver(sp.csc_matrix((self.n, self.n)), q, A, b,
                                                  self._cones(), settings)
        else:
            self._solver.update(A=data, b=b)
        sol = self._solver.solve()
        status = str(sol.status)
        if status not in ("Solved", "AlmostSolved"):
            return ForceSolution(np.zeros((N, 3)), -np.inf, status.lower(), np.full(6, np.inf))
        x = np.asarray(sol.x)
        f = np.where(active[:, None], x[:3 * N].reshape(N, 3), 0.0) * sc
        return ForceSolution(f, float(x[S]) * sc, "optimal" if status == "Solved"
                             else "optimal_inaccurate", x[E:E + 6] * sc)
