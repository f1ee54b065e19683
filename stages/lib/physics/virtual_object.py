"""Wimböck et al.'s virtual object: a frame defined by the fingertip positions alone, and the
object-level potentials whose gradients make the object impedance controller.

The frame (Wimböck et al., eqs. 2-4). Its origin is the mean of the N fingertip centres x_i.
Its orientation comes from two vectors a and b, each a fixed combination of the fingertips:
r1 is the normalised sum of a/|a| and b/|b|, r3 is along a x b, and r2 = r3 x r1. For four
fingers a = x1 - x3 and b = x2 - x4, as in the paper. For three or five fingers (the paper
asks only that every element depend on each finger), this module uses a = x1 - mean(x2..xN),
the first finger (the thumb) against the others, and b = x2 - xN, across the others. Fewer
than three fingertips do not define an orientation.

Derivatives are exact. A change dx of the stacked fingertips (3N) moves the origin by
``J_pos dx`` and turns the frame by the world angular velocity ``J_rot dx``, with
J_rot = 1/2 sum_k [r_k]x dr_k/dx (for an orthonormal frame, omega = 1/2 sum_k r_k x r_k').

The potentials (Wimböck et al., eqs. 7 and 17), each with its gradient with respect to x:
- translation: V_t = 1/2 e_b^T K_t e_b, where e_b = R^T (x_O - x_des) is the error in the
  virtual frame;
- rotation: V_r = 2 eps^T K_r eps, where (eps, eta) is the quaternion of R^T R_des, taken
  with eta >= 0;
- connecting springs: V_c = 1/2 sum_i K_c,i (|x_i - x_O| - l_i)^2.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from stages.lib.geometry import so3


@lru_cache(maxsize=None)
def _constants(n: int) -> tuple[np.ndarray, ...]:
    """alpha, beta, d a / d x, d b / d x, d x_O / d x and the pattern of d |d_i| / d x."""
    alpha, beta = mixing(n)
    for v in (alpha, beta):
        v.setflags(write=False)
    return (alpha, beta, np.kron(alpha[None], np.eye(3)), np.kron(beta[None], np.eye(3)),
            np.kron(np.full((1, n), 1.0 / n), np.eye(3)),
            np.kron(np.eye(n) - 1.0 / n, np.ones((1, 3))))


def mixing(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The weights (alpha, beta) with a = sum alpha_i x_i and b = sum beta_i x_i."""
    if n < 3:
        raise ValueError(f"a virtual object frame needs at least 3 fingertips, got {n}")
    alpha, beta = np.zeros(n), np.zeros(n)
    if n == 4:
        alpha[[0, 2]] = 1.0, -1.0
        beta[[1, 3]] = 1.0, -1.0
    else:
        alpha[0], alpha[1:] = 1.0, -1.0 / (n - 1)
        beta[1], beta[-1] = 1.0, -1.0
    return alpha, beta


def _unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """v/|v| and its Jacobian (I - u u^T)/|v|."""
    n = math.sqrt(float(v @ v))
    u = v / n
    return u, (np.eye(3) - np.outer(u, u)) / n


@dataclass(frozen=True)
class Frame:
    pos: np.ndarray  # (3,) x_O
    R: np.ndarray  # (3, 3) columns r1, r2, r3
    J_pos: np.ndarray  # (3, 3N) d x_O / d x
    J_rot: np.ndarray  # (3, 3N) world angular velocity per d x


def frame(x: np.ndarray) -> Frame:
    """The virtual object frame of the fingertips x (N, 3), with its Jacobians."""
    x = np.asarray(x, dtype=float)
    n = len(x)
    alpha, beta, A, B, J_pos, _ = _constants(n)  # A, B: (3, 3N)
    a, b = alpha @ x, beta @ x
    ua, Pa = _unit(a)
    ub, Pb = _unit(b)
    r1, P1 = _unit(ua + ub)
    r3, P3 = _unit(so3.cross(a, b))
    r2 = so3.cross(r3, r1)
    D1 = P1 @ (Pa @ A + Pb @ B)
    D3 = P3 @ (-so3.skew(b) @ A + so3.skew(a) @ B)
    D2 = -so3.skew(r1) @ D3 + so3.skew(r3) @ D1
    J_rot = 0.5 * (so3.skew(r1) @ D1 + so3.skew(r2) @ D2 + so3.skew(r3) @ D3)
    return Frame(x.mean(axis=0), np.column_stack([r1, r2, r3]), J_pos, J_rot)


def quat_error(R: np.ndarray, R_des: np.ndarray) -> tuple[np.ndarray, float]:
    """(eps, eta): the quaternion of R^T R_des, its scalar part made non-negative."""
    q = so3.from_matrix(R.T @ R_des)
    if q[3] < 0.0:
        q = -q
    return q[:3], float(q[3])


@dataclass(frozen=True)
class Potentials:
    """The three potentials' values, their gradient with respect to x (3N), and what 004
    plots: the object impedance force f_O and torque m_O (in the virtual frame) and the
    connecting forces (the springs' tensions, positive when they pull a fingertip in)."""

    V_t: float
    V_r: float
    V_c: float
    grad: np.ndarray  # (3N,)
    f_O: np.ndarray  # (3,)
    m_O: np.ndarray  # (3,)
    f_conn: np.ndarray  # (N,)
    J_t: np.ndarray  # (3, 3N) d e_b / d x
    J_r: np.ndarray  # (3, 3N) body angular velocity per d x
    J_conn: np.ndarray  # (N, 3N) d |x_i - x_O| / d x


def potentials(x: np.ndarray, pos_des: np.ndarray, R_des: np.ndarray, K_t: np.ndarray,
               K_r: np.ndarray, K_c: np.ndarray, rest: np.ndarray,
               fr: Frame | None = None) -> Potentials:
    """V_t, V_r and V_c at the fingertips x (N, 3) for the desired frame (pos_des, R_des),
    the diagonal stiffnesses K_t (3,), K_r (3,), K_c (N,) and rest lengths (N,)."""
    x = np.asarray(x, dtype=float)
    n = len(x)
    fr = frame(x) if fr is None else fr
    R = fr.R
    e_b = R.T @ (fr.pos - np.asarray(pos_des, float))
    J_r = R.T @ fr.J_rot
    # d e_b = R^T d x_O + [e_b]x omega_b  (the frame turns under the error)
    J_t = R.T @ fr.J_pos + so3.skew(e_b) @ J_r
    V_t = 0.5 * float(e_b @ (K_t * e_b))
    grad = J_t.T @ (K_t * e_b)
    eps, eta = quat_error(R, np.asarray(R_des, float))
    V_r = 2.0 * float(eps @ (K_r * eps))
    # d eps = -1/2 (eta I - [eps]x) omega_b
    J_eps = -0.5 * (eta * np.eye(3) - so3.skew(eps))
    grad = grad + J_r.T @ (J_eps.T @ (4.0 * K_r * eps))
    d = x - fr.pos
    dist = np.linalg.norm(d, axis=1)
    u = d / dist[:, None]
    # d |d_i| / d x_j = u_i^T (delta_ij - 1/N)
    J_conn = _constants(n)[5] * np.tile(u, (1, n))
    s = np.asarray(K_c, float) * (dist - np.asarray(rest, float))
    V_c = 0.5 * float(np.sum(s * (dist - rest)))
    grad = grad + J_conn.T @ s
    m_O = -J_eps.T @ (4.0 * K_r * eps)
    return Potentials(V_t, V_r, V_c, grad, -K_t * e_b, m_O, s, J_t, J_r, J_conn)
