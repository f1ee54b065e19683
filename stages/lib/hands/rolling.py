"""Rolling of a sphere fingertip on an object (Härtl 1995, section 2.5, eqs. 2.20-2.32): given
the object's motion, the finger's joint rates and the rates of the contact point over both
surfaces follow from three constraints at the contact,

    no slip (2.21)       J(q) q' = v_o + w_o x (c - p_o)
                          (the two material points at the contact move alike)
    tangential (2.24)    R_tip u' = R_o r'
                          (the contact moves over both surfaces alike)
    normal (2.26)        w_tip x n_t + R_tip u' / rho = -(w_o x n_o + R_o W(r) r')
                          (the tangent planes stay together; W = dn/dr of the object)

with u the contact on the fingertip sphere (radius rho, last-link frame), r the contact on the
object (object frame), n_t = R_tip u / rho and n_o = R_o n(r). u' and r' are tangent to their
surfaces, two unknowns each in a tangent basis, as Härtl's contact parameters eta and xi; the
nine equations in dof + 4 unknowns (Härtl's M' q = R' (v_o, w_o), 9 x 7 for three joints) are
solved with the left generalised inverse, and integrated with RK4. Everything here is in the
palm frame.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from stages.lib.geometry import so3
from stages.lib.hands.kinematics import finger_fk, point_jacobian
from stages.lib.hands.morphology import Finger


@dataclass
class Rolled:
    q: np.ndarray  # (T, dof) joint coordinates
    u: np.ndarray  # (T, 3) contact on the fingertip (last-link frame)
    r: np.ndarray  # (T, 3) contact on the object (object frame)
    contact: np.ndarray  # (T, 3) the contact point (palm frame)
    residual: np.ndarray  # (T,) norm of the unsolved part of the nine equations (m/s)


def _coupling(f: Finger) -> np.ndarray:
    C = np.zeros((f.joints, f.dof))
    C[np.arange(f.joints), f.source] = f.ratio
    return C


def rates(f: Finger, shape, q: np.ndarray, u: np.ndarray, r: np.ndarray, R_o: np.ndarray,
          p_o: np.ndarray, v_o: np.ndarray, w_o: np.ndarray
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """(q', u', r', residual) at one instant: the object at (R_o, p_o) moving with (v_o, w_o),
    all in the palm frame."""
    st = finger_fk(f, q[None])
    R_tip, tip = st.R_tip[0], st.tip[0]
    rho = float(np.linalg.norm(u))
    c = tip + R_tip @ u
    J = point_jacobian(st, c[None], f)[0]  # (3, dof)
    W_tip = st.w[0].T @ _coupling(f)  # (3, dof): w_tip = W_tip q'
    n_t = R_tip @ u / rho
    n_b, dn = shape.normal_jacobian(r[None])
    n_b, dn = n_b[0], dn[0]
    n_o = R_o @ n_b
    E = so3.tangent_basis(u / rho).T  # (3, 2) tangents of the fingertip at u
    B = so3.tangent_basis(n_b).T  # (3, 2) tangents of the object at r
    dof = f.dof
    M = np.zeros((9, dof + 4))
    rhs = np.zeros(9)
    M[0:3, :dof] = J
    rhs[0:3] = v_o + so3.cross(w_o, c - p_o)
    M[3:6, dof:dof + 2] = R_tip @ E
    M[3:6, dof + 2:] = -R_o @ B
    M[6:9, :dof] = -so3.skew(n_t) @ W_tip
    M[6:9, dof:dof + 2] = R_tip @ E / rho
    M[6:9, dof + 2:] = R_o @ dn @ B
    rhs[6:9] = -so3.cross(w_o, n_o)
    sol, *_ = np.linalg.lstsq(M, rhs, rcond=None)
    return (sol[:dof], E @ sol[dof:dof + 2], B @ sol[dof + 2:],
            float(np.linalg.norm(M @ sol - rhs)))


def integrate(f: Finger, shape, q0: np.ndarray, u0: np.ndarray, r0: np.ndarray,
              t: np.ndarray, p_o: np.ndarray, quat_o: np.ndarray, substeps: int = 2,
              stop: Callable[[np.ndarray, np.ndarray, float], bool] | None = None) -> Rolled:
    """Pure rolling from (q0, u0, r0) at t[0] along the object's path (positions p_o (T, 3)
    and orientations quat_o (T, 4), palm frame; between frames the object moves at constant
    linear and angular velocity), by RK4 with ``substeps`` steps per frame; after each step
    u is put back on the fingertip sphere and r on the object's surface. With ``stop``,
    called after every frame with (q before, q after, the frame's worst residual), the
    integration ends at the first frame it returns True for (the frames so far are
    returned, that one included)."""
    T = len(t)
    rho = float(np.linalg.norm(u0))
    q, u, r = (np.array(x, dtype=float) for x in (q0, u0, r0))
    out_q, out_u, out_r = [q.copy()], [u.copy()], [r.copy()]
    res = [0.0]
    for k in range(T - 1):
        dt = float(t[k + 1] - t[k])
        v = (p_o[k + 1] - p_o[k]) / dt
        w = so3.log(so3.mul(quat_o[k + 1], so3.conj(quat_o[k]))) / dt
        R0 = so3.to_matrix(quat_o[k])
        h = dt / substeps
        worst = 0.0

        def deriv(tau: float, y: tuple) -> tuple:
            R = so3.to_matrix(so3.exp(w * tau)) @ R0
            dq, du, dr, e = rates(f, shape, y[0], y[1], y[2], R, p_o[k] + v * tau, v, w)
            nonlocal worst
            worst = max(worst, e)
            return dq, du, dr

        tau = 0.0
        for _ in range(substeps):
            y = (q, u, r)
            k1 = deriv(tau, y)
            k2 = deriv(tau + h / 2, tuple(a + h / 2 * b for a, b in zip(y, k1)))
            k3 = deriv(tau + h / 2, tuple(a + h / 2 * b for a, b in zip(y, k2)))
            k4 = deriv(tau + h, tuple(a + h * b for a, b in zip(y, k3)))
            q, u, r = (a + h / 6 * (b1 + 2 * b2 + 2 * b3 + b4)
                       for a, b1, b2, b3, b4 in zip(y, k1, k2, k3, k4))
            u = rho * u / np.linalg.norm(u)
            r = shape.project(r[None])[0][0]
            tau += h
        out_q.append(q.copy())
        out_u.append(u.copy())
        out_r.append(r.copy())
        res.append(worst)
        if stop is not None and stop(out_q[-2], q, worst):
            break
    Q, U = np.array(out_q), np.array(out_u)
    st = finger_fk(f, Q)
    contact = st.tip + np.einsum("tab,tb->ta", st.R_tip, U)
    return Rolled(Q, U, np.array(out_r), contact, np.array(res))
