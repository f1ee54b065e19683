"""The per-frame grasp analysis: wrench-space quality, the exact-cone epsilon, optimal grasp
forces and joint torques, on a whole-hand plan (with the hand's Jacobians and torque limits)
or on a floating plan alone (wrench-space metrics and forces, no torques)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from stages.lib.geometry import so3
from stages.grasp_quality.forces import GraspForces
from stages.lib.grasp_analysis.wrench import (exact_epsilon, l1_quality, linf_epsilon,
                                 linf_quality, pyramid_edges, wrench_maps, wrenches)
from stages.lib.hands.kinematics import finger_fk, point_jacobian, tip_point
from stages.lib.hands.morphology import Hand

#: pyramid edge counts whose linearisation error against the exact cone is reported
LINEARISATION_EDGES = (4, 8, 16)


def required_wrenches(t: np.ndarray, p: np.ndarray, q: np.ndarray, mass: float,
                      inertia: np.ndarray, gravity: np.ndarray) -> np.ndarray:
    """(T, 6) the wrench the contacts must give the object (world; torque about the centre
    of mass): m (x'' - g) and R (I w' + w x I w), the object at rest before and after the
    plan, body rates from log(q_{t-1}^* q_t) / dt (the floating stage's discretisation)."""
    dt = float(t[1] - t[0])
    pad = np.vstack([p[:1], p, p[-1:]])
    acc = (pad[2:] - 2 * pad[1:-1] + pad[:-2]) / dt**2
    qpad = np.vstack([q[:1], q, q[-1:]])
    phi = so3.log(so3.mul(so3.conj(qpad[:-1]), qpad[1:]))
    w = (phi[1:] + phi[:-1]) / (2 * dt)
    wd = (phi[1:] - phi[:-1]) / dt**2
    Ldot = wd @ inertia.T + np.cross(w, w @ inertia.T)
    return np.concatenate([mass * (acc - gravity), so3.rotate(q, Ldot)], axis=1)


def balance_matrix(points: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """(6, 3N): contact forces (world) -> net force and torque about ``centre``."""
    N = len(points)
    G = np.zeros((6, 3 * N))
    for i, r in enumerate(points - centre):
        G[:3, 3 * i:3 * i + 3] = np.eye(3)
        G[3:, 3 * i:3 * i + 3] = so3.skew(r)
    return G


@dataclass
class HandFrames:
    """What the torque analysis needs of a whole-hand plan."""

    hand: Hand
    base_R: np.ndarray
    q: np.ndarray  # (T, nq)
    u: np.ndarray  # (T, N_h, 3) fingertip contact points, last-link frames
    finger_of_contact: np.ndarray  # (N_h,)

    def torque_map(self, t: int, N: int) -> np.ndarray:
        """(nq, 3N): J^T of every hand contact's fingertip point, world forces -> joint
        torques (environment contacts, the last N - N_h, give none)."""
        hand = self.hand
        A = np.zeros((hand.nq, 3 * N))
        slices = hand.q_slices()
        for j, i in enumerate(self.finger_of_contact):
            f, s = hand.fingers[int(i)], slices[int(i)]
            st = finger_fk(f, self.q[t:t + 1, s])
            J = point_jacobian(st, tip_point(st, self.u[t:t + 1, j]), f)[0]  # palm frame
            A[s, 3 * j:3 * j + 3] = J.T @ self.base_R.T
        return A


class FrameAnalysis:
    """Everything per frame; the force programme is built once and re-solved."""

    def __init__(self, N: int, mu: np.ndarray, length: float, params: dict[str, Any],
                 hand: HandFrames | None, force_scale: float) -> None:
        self.N, self.mu, self.length = N, np.asarray(mu, dtype=float), float(length)
        self.m = int(params["edges"])
        self.exact_tol = float(params["exact_tol"])
        self.linf_hull = bool(params["linf_hull"])
        self.hand = hand
        nq = hand.hand.nq if hand is not None else 0
        self.forces = GraspForces(N, self.mu, float(params["max_normal_force"]), nq,
                                  str(params["cone"]), force_scale)

    def quality(self, points: np.ndarray, normals_in: np.ndarray, centre: np.ndarray,
                active: np.ndarray, exact: bool = True) -> dict[str, Any]:
        """Wrench-space measures of the active contacts."""
        k = np.flatnonzero(active)
        out: dict[str, Any] = {"epsilon_l1": 0.0, "volume_l1": 0.0, "epsilon_linf": 0.0,
                               "volume_linf": 0.0, "force_closure": False,
                               "epsilon_exact": 0.0, "epsilon_exact_gap": 0.0,
                               "linearisation_error": np.full(len(LINEARISATION_EDGES),
                                                              np.nan)}
        if len(k) < 2:
            return out
        G = wrench_maps(points[k], centre, self.length)
        W = wrenches(G, pyramid_edges(normals_in[k], self.mu[k], self.m))
        l1 = l1_quality(W)
        out.update(epsilon_l1=l1.epsilon, volume_l1=l1.volume, force_closure=l1.force_closure)
        if not exact:  # the costlier measures are left for other frames
            out.update(epsilon_linf=np.nan, volume_linf=np.nan, epsilon_exact=np.nan,
                       epsilon_exact_gap=np.nan)
            return out
        if self.linf_hull:  # exact but slow: the Minkowski sum's hull
            li = linf_quality(W)
            out.update(epsilon_linf=li.epsilon, volume_linf=li.volume)
        else:
            out.update(epsilon_linf=linf_epsilon(W, l1.directions) if l1.force_closure
                       else 0.0, volume_linf=np.nan)
        if l1.force_closure:
            ex = exact_epsilon(G, normals_in[k], self.mu[k], self.exact_tol, inner=l1,
                               m=self.m)
            out.update(epsilon_exact=ex.epsilon, epsilon_exact_gap=ex.epsilon - ex.lower)
            errs = []
            for m in LINEARISATION_EDGES:
                em = l1_quality(wrenches(G, pyramid_edges(normals_in[k], self.mu[k], m)))
                errs.append(1.0 - em.epsilon / ex.epsilon if ex.epsilon > 0 else np.nan)
            out["linearisation_error"] = np.asarray(errs)
        return out

    def optimal(self, t: int, points: np.ndarray, normals_in: np.ndarray,
                centre: np.ndarray, active: np.ndarray, wrench: np.ndarray,
                tau_min: np.ndarray | None, tau_max: np.ndarray | None):
        G = balance_matrix(points, centre)
        A = self.hand.torque_map(t, self.N) if self.hand is not None else None
        sol = self.forces.solve(G, wrench, normals_in, active, A, tau_min, tau_max)
        return sol, A
