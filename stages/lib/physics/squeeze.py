"""An internal squeeze for the track controller: forces F_i added to the plan's fingertip
forces f_i that change nothing on the object (sum F_i = 0, sum r_i x F_i = 0: the null space
of the grasp map) and bring every contact force inside a narrowed friction cone and above a
least normal force. The plan's forces sit on the edge of the cone wherever the plan slides
or needs little grip; a simulator's soft contacts, and a real hand's, then slip. Per frame,
the smallest such squeeze (least squares) is a second-order cone programme. If none exists
(the plan's own forces are far outside the narrowed cones, or the normal floor cannot be
met), the frame keeps the plan's forces and is counted.
"""
from __future__ import annotations

from typing import Any, Mapping

# loaded with the module, by the stages that simulate, not inside a timed trial
import cvxpy as cp
import numpy as np

from stages.lib.geometry import so3


class Squeeze:
    """The programme for N hand contacts, built once (its data are cvxpy parameters)."""

    def __init__(self, n: int):
        self.n = n
        self.F = cp.Variable((n, 3))
        self.P = [cp.Parameter((3, 3)) for _ in range(n)]  # tangential projectors
        self.S = [cp.Parameter((3, 3)) for _ in range(n)]  # [r_i]x
        self.mu_n = cp.Parameter((n, 3))  # mu * inward normal
        self.n_in = cp.Parameter((n, 3))
        # the plan's forces enter through their products with the data above, so that the
        # programme stays parametrised (DPP) and compiles once
        self.Pf = cp.Parameter((n, 3))  # P_i f_i
        self.mu_f = cp.Parameter(n)  # mu_i n_i . f_i
        self.n_f = cp.Parameter(n)  # n_i . f_i
        self.floor = cp.Parameter(n)  # least normal force (very negative where inactive)
        self.free = cp.Parameter(n, nonneg=True)  # 1 for active contacts, 0 to fix F_i = 0
        cons = [cp.sum(self.F, axis=0) == 0,
                sum(self.S[i] @ self.F[i] for i in range(n)) == 0]
        for i in range(n):
            cons += [cp.norm(self.Pf[i] + self.P[i] @ self.F[i])
                     <= self.mu_f[i] + self.mu_n[i] @ self.F[i],
                     self.n_f[i] + self.n_in[i] @ self.F[i] >= self.floor[i],
                     cp.abs(self.F[i]) <= 1e3 * self.free[i]]
        self.problem = cp.Problem(cp.Minimize(cp.sum_squares(self.F)), cons)

    def solve(self, r: np.ndarray, n_in: np.ndarray, f: np.ndarray, active: np.ndarray,
              mu: np.ndarray, floor: float) -> tuple[np.ndarray, bool]:
        """Internal forces (N, 3) for contact points r (N, 3, from the object's origin),
        inward normals n_in, the plan's forces f (N, 3) on the object, active contacts and
        their narrowed friction coefficients mu (N,); and whether the programme found one."""
        f = np.where(active[:, None], f, 0.0)
        P = np.eye(3)[None] - n_in[:, :, None] * n_in[:, None, :]
        for i in range(self.n):
            self.P[i].value = P[i]
            self.S[i].value = so3.skew(r[i])
        mu_n = np.asarray(mu, float)[:, None] * n_in
        self.mu_n.value = mu_n
        self.n_in.value = np.asarray(n_in, float)
        self.Pf.value = np.einsum("nij,nj->ni", P, f)
        self.mu_f.value = np.einsum("ni,ni->n", mu_n, f)
        self.n_f.value = np.einsum("ni,ni->n", n_in, f)
        self.floor.value = np.where(active, floor, -1e3)
        self.free.value = active.astype(float)
        try:
            self.problem.solve(solver="CLARABEL")
        except Exception:  # a numerically failed solve keeps the plan's forces
            return np.zeros((self.n, 3)), False
        if self.problem.status not in ("optimal", "optimal_inaccurate") or self.F.value is None:
            return np.zeros((self.n, 3)), False
        return np.where(active[:, None], np.asarray(self.F.value, float), 0.0), True


def squeeze_torques(scene: Any, plan: Mapping[str, np.ndarray], mu: np.ndarray, margin: float,
                    floor: float) -> tuple[np.ndarray, int]:
    """The hand's coordinate torques (T, nq) that apply the squeeze at the plan's frames,
    through the Jacobians of the fingertips' contact points at the planned q; and how many
    frames have none. ``mu`` (C,) per plan contact, narrowed by ``margin``."""
    hand = np.flatnonzero(~np.asarray(plan["contact_is_environment"], bool))
    fingers = np.asarray(plan["finger_of_contact"], int)
    T, n = len(plan["t"]), len(hand)
    out = np.zeros((T, scene.hand.nq))
    if n < 2:
        return out, 0
    prog = Squeeze(n)
    bad = 0
    for k in range(T):
        active = np.asarray(plan["contact_c"])[k, hand] > 0.5
        if active.sum() < 2:
            continue
        r = np.asarray(plan["contact_pos_world"])[k, hand] - plan["object_pos"][k]
        n_in = -np.asarray(plan["contact_normal_world"])[k, hand]
        F, ok = prog.solve(r, n_in, np.asarray(plan["contact_force_world"])[k, hand], active,
                           margin * np.asarray(mu, float)[hand], floor)
        bad += not ok
        if ok:
            J = scene.tip_jacobians(plan["q"][k], plan["fingertip_contact_world"][k], fingers)
            out[k] = np.einsum("nij,ni->j", J, F)
    return out, bad
