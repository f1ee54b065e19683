"""A closed hand's grasp, contact by contact: its quality (the L1 epsilon and volume of the
pyramid cones, the exact cones' epsilon; Ferrari and Canny, as GraspIt! gives them), the
joint torques that hold the object's weight and a disturbance, and the pressure each contact
puts on a soft finger pad (003's "finger pressure").

The contacts are wherever a link or a fingertip touches the object (every phalanx, the palm's
links too), each with its inward normal: the direction in which the hand pushes the object.

Holding: the contact forces f_i in their friction cones (|f_t| <= mu f_n) balance the
object, sum_i (f_i, (p_i - c) x f_i) + w = 0, for the external wrench w (the weight, and the
weight plus a disturbance force along each of the six palm-frame directions); each drive's
torque is tau = sum_i J_i^T f_i (J_i the Jacobian of the contact point on its link); the
forces minimise the largest torque ratio |tau| / tau_max (a second-order cone programme,
Clarabel through cvxpy).

Pressure: a fingertip or phalanx pad is an elastic half-sphere of the body's radius R
pressed on the object (Hertz): contact radius a = (3 F R / (4 E*))^(1/3), E* = E / (1 - nu^2)
(a rigid object), mean pressure F / (pi a^2), peak 1.5 times it.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from stages.lib.grasp_analysis.wrench import (exact_epsilon, l1_quality, pyramid_edges,
                                              wrench_maps, wrenches)
from stages.lib.hands.kinematics import finger_fk
from stages.lib.hands.morphology import Hand

#: the six palm-frame directions a disturbance is tried along
DIRECTIONS = np.vstack([np.eye(3), -np.eye(3)])


@dataclass
class Quality:
    epsilon: float  # L1, the m-edge pyramid's
    volume: float
    epsilon_exact: float  # L1, the exact cones'
    force_closure: bool


def quality(points: np.ndarray, normals: np.ndarray, mu: np.ndarray, centre: np.ndarray,
            length: float, m: int = 8) -> Quality:
    G = wrench_maps(points, centre, length)
    inner = l1_quality(wrenches(G, pyramid_edges(normals, mu, m)))
    exact = exact_epsilon(G, normals, mu, inner=inner, m=m)
    return Quality(inner.epsilon, inner.volume, exact.epsilon, exact.epsilon > 0)


def contact_jacobian(hand: Hand, q: np.ndarray, finger: int, link: int,
                     point: np.ndarray) -> np.ndarray:
    """(3, nq): d point / dq of a point fixed to ``link`` of ``finger`` (the tip: link =
    joints), couplings summed."""
    f = hand.fingers[finger]
    s = hand.q_slices()[finger]
    st = finger_fk(f, np.asarray(q, dtype=float)[None, s])
    J = np.cross(st.w[0], point[None, :] - st.o[0]).T  # (3, joints)
    J[:, np.arange(f.joints) > link] = 0.0
    out = np.zeros((3, hand.nq))
    for i in range(f.joints):
        out[:, s.start + int(f.source[i])] += f.ratio[i] * J[:, i]
    return out


@dataclass
class Holding:
    torque_ratio: float  # the largest |tau| / tau_max; inf where no forces hold it
    forces: np.ndarray  # (N, 3) contact forces on the object (palm frame)
    torques: np.ndarray  # (nq,)


class Holder:
    """The holding programme of one grasp, built once: each call balances another external
    wrench (force, torque about ``centre``) with the contact forces of the smallest largest
    torque ratio. The wrench is the programme's one parameter, so the disturbances re-solve
    without building the programme again."""

    def __init__(self, points: np.ndarray, normals: np.ndarray, mu: np.ndarray,
                 centre: np.ndarray, jacobians: Sequence[np.ndarray], tau_max: np.ndarray
                 ) -> None:
        import cvxpy as cp

        self.N, self.tau_max = len(points), np.asarray(tau_max, float)
        if self.N == 0:
            return
        # the forces contact by contact (3N); G maps them to the wrench, J^T to the torques
        G = wrench_maps(points, centre, 1.0).transpose(1, 0, 2).reshape(6, 3 * self.N)
        self.JT = np.vstack([np.asarray(J, float) for J in jacobians]).T  # (nq, 3N)
        self.F, t = cp.Variable(3 * self.N), cp.Variable()
        self.wrench = cp.Parameter(6)
        cons = [G @ self.F + self.wrench == 0,
                cp.abs(cp.multiply(self.JT @ self.F, 1.0 / self.tau_max)) <= t]
        for i, n in enumerate(np.asarray(normals, float)):
            f = self.F[3 * i:3 * i + 3]
            cons.append(cp.norm((np.eye(3) - np.outer(n, n)) @ f) <= float(mu[i]) * (n @ f))
        self.problem = cp.Problem(cp.Minimize(t), cons)

    def __call__(self, wrench: np.ndarray) -> Holding:
        import cvxpy as cp

        nq = len(self.tau_max)
        failed = Holding(np.inf, np.zeros((self.N, 3)), np.zeros(nq))
        if self.N == 0:
            return failed
        self.wrench.value = np.asarray(wrench, float)
        try:
            self.problem.solve(solver=cp.CLARABEL)
        except cp.error.SolverError:
            return failed
        if self.problem.status not in ("optimal", "optimal_inaccurate") or self.F.value is None:
            return failed
        torques = self.JT @ self.F.value
        return Holding(float(np.max(np.abs(torques) / self.tau_max)),
                       np.asarray(self.F.value).reshape(self.N, 3), torques)


def hold(points: np.ndarray, normals: np.ndarray, mu: np.ndarray, centre: np.ndarray,
         jacobians: Sequence[np.ndarray], tau_max: np.ndarray, wrench: np.ndarray) -> Holding:
    """The contact forces that balance ``wrench`` (force, torque about ``centre``) with the
    smallest largest torque ratio."""
    return Holder(points, normals, mu, centre, jacobians, tau_max)(wrench)


def hertz(force: np.ndarray, radius: np.ndarray, modulus: float, poisson: float
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Contact radius (m), mean and peak pressure (Pa) of elastic pads of ``radius`` pressed
    with normal ``force`` on a rigid object."""
    E = modulus / (1.0 - poisson ** 2)
    Fn = np.maximum(np.asarray(force, float), 0.0)
    a = np.cbrt(3.0 * Fn * np.asarray(radius, float) / (4.0 * E))
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(a > 0, Fn / (np.pi * a ** 2), 0.0)
    return a, mean, 1.5 * mean


def manipulability(J: np.ndarray) -> tuple[float, np.ndarray]:
    """Yoshikawa's measure sqrt(det(J J^T)) of a fingertip's (3, dof) Jacobian, and the
    semi-axes of its velocity ellipsoid (the singular values of J, rad/s -> m/s; those of
    the force ellipsoid are their inverses); 0 where the finger cannot move its tip in some
    direction (fewer than three coordinates, or a singular posture)."""
    sv = np.linalg.svd(np.asarray(J, float), compute_uv=False)
    axes = np.zeros(3)
    axes[:len(sv)] = sv[:3]
    return float(np.prod(axes)), axes
