"""Batched forward kinematics and Jacobians of the morphology's chains (numpy, vectorised over
configurations), and their derivatives with respect to the morphology parameters.

For finger joint i with world axis w_i and position o_i, a point p on the finger moves with
dp/dq_i = w_i x (p - o_i); the fingertip centre moves with dp/dl_i = d_i (the world direction
of link i) and dp/d base_pos = R_palm. For an axis parameter a_i (the unnormalised axis in the
parent frame), the rotation exp(q_i a_i/|a_i|) changes by a world rotation vector
J_l(q_i u_i) q_i (I - u_i u_i^T)/|a_i| da_i (u_i the unit axis), which moves every point beyond
joint i about o_i.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stages.lib.geometry import so3
from stages.lib.hands.morphology import Finger, Hand

EX = np.array([1.0, 0.0, 0.0])


_EYE3 = np.eye(3)
_EYE3.flags.writeable = False


def _rodrigues(K: np.ndarray, KK: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices exp(angle * axis) for angles (B,) about a unit axis given by
    K = [axis]x and KK = K^2: Rodrigues, R = I + sin(a) K + (1 - cos(a)) K^2."""
    a = np.asarray(angle, dtype=float)[:, None, None]
    return _EYE3 + np.sin(a) * K + (1.0 - np.cos(a)) * KK


@dataclass
class _FingerConstants:
    """What forward kinematics needs of a finger beyond its joint angles, computed once per
    geometry: the base rotation, each axis's [a]x and [a]x^2, and whether q are the angles."""

    key: tuple[bytes, ...]
    R_base: np.ndarray  # (3, 3)
    K: np.ndarray  # (k, 3, 3)
    KK: np.ndarray  # (k, 3, 3)
    uncoupled: bool


def finger_constants(f: Finger) -> _FingerConstants:
    """The finger's kinematic constants, cached on the finger and recomputed when its base
    orientation, axes or joint coupling change (inverse kinematics evaluates one finger
    thousands of times)."""
    key = (f.base_quat.tobytes(), f.axes.tobytes(), f.ratio.tobytes(), f.source.tobytes())
    c = f.__dict__.get("_fk_constants")
    if c is None or c.key != key:
        K = np.stack([so3.skew(a) for a in f.axes])
        c = _FingerConstants(key, so3.to_matrix(f.base_quat), K,
                             np.stack([Ki @ Ki for Ki in K]),
                             bool(f.dof == f.joints and np.all(f.ratio == 1.0)))
        f.__dict__["_fk_constants"] = c
    return c


@dataclass
class ChainState:
    """Frames of one finger for a batch of configurations (palm frame)."""

    R: np.ndarray  # (B, k, 3, 3) orientation of link i
    o: np.ndarray  # (B, k, 3) position of joint i
    w: np.ndarray  # (B, k, 3) axis of joint i (palm frame)
    tip: np.ndarray  # (B, 3) fingertip centre
    R_tip: np.ndarray  # (B, 3, 3) orientation of the last link


def finger_fk(f: Finger, q: np.ndarray, joint_angles: bool = False) -> ChainState:
    """Forward kinematics of one finger; q (B, dof), or (B, k) joint angles."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    if not joint_angles:
        q = f.joint_angles(q)
    B, k = q.shape
    c = finger_constants(f)
    R = np.empty((B, k, 3, 3))
    o = np.empty((B, k, 3))
    w = np.empty((B, k, 3))
    R_prev = np.broadcast_to(c.R_base, (B, 3, 3))
    p = np.broadcast_to(f.base_pos, (B, 3)).copy()
    for i in range(k):
        if i > 0:
            p = p + f.lengths[i - 1] * R_prev[:, :, 0]
        o[:, i] = p
        w[:, i] = R_prev @ f.axes[i]
        R_prev = R_prev @ _rodrigues(c.K[i], c.KK[i], q[:, i])
        R[:, i] = R_prev
    tip = p + f.lengths[-1] * R_prev[:, :, 0]
    return ChainState(R, o, w, tip, R_prev)


def point_jacobian(state: ChainState, points: np.ndarray, f: Finger | None = None
                   ) -> np.ndarray:
    """d point / dq for points (B, 3) rigidly attached to the last link: (B, 3, k) per joint,
    or (B, 3, dof) per coordinate when the finger is given (coupled joints summed)."""
    J = so3.cross(state.w, points[:, None, :] - state.o).transpose(0, 2, 1)
    if f is None or finger_constants(f).uncoupled:
        return J
    out = np.zeros(J.shape[:2] + (f.dof,))
    for i in range(f.joints):
        out[:, :, f.source[i]] += f.ratio[i] * J[:, :, i]
    return out


def hand_fk(hand: Hand, q: np.ndarray) -> np.ndarray:
    """Fingertip centres (B, n_fingers, 3) in the palm frame; q (B, nq)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    return np.stack([finger_fk(f, q[:, s]).tip for f, s in zip(hand.fingers, hand.q_slices())],
                    axis=1)


def tip_point(state: ChainState, offset_local: np.ndarray) -> np.ndarray:
    """A point on the fingertip given in the last link's frame (B, 3) -> palm frame."""
    return state.tip + np.einsum("bij,bj->bi", state.R_tip, offset_local)


def morphology_jacobians(f: Finger, q: np.ndarray, axes_raw: np.ndarray | None = None,
                         offset_local: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Derivatives of a fingertip point (palm frame) with respect to the morphology:
    ``lengths`` (B, 3, k), ``base_pos`` (B, 3, 3), ``axes`` (B, 3, k, 3) with respect to the
    unnormalised axis vectors ``axes_raw`` (default: the unit axes themselves). The point is
    the tip centre, or ``offset_local`` (B, 3) from it in the last link's frame."""
    q = f.joint_angles(np.atleast_2d(np.asarray(q, dtype=float)))
    s = finger_fk(f, q, joint_angles=True)
    B, k = q.shape
    point = s.tip if offset_local is None else tip_point(s, offset_local)
    # link directions: link i runs along the x axis of link frame i
    d_len = s.R[:, :, :, 0].transpose(0, 2, 1)  # (B, 3, k)
    d_base = np.broadcast_to(np.eye(3), (B, 3, 3)).copy()
    raw = f.axes if axes_raw is None else np.asarray(axes_raw, dtype=float)
    d_axes = np.zeros((B, 3, k, 3))
    R_base = finger_constants(f).R_base
    for i in range(k):
        a = raw[i]
        na = np.linalg.norm(a)
        u = a / na
        du_da = (np.eye(3) - np.outer(u, u)) / na  # d unit axis / d raw axis
        # rotation exp(q u): perturbing u by du rotates (in the parent frame) by
        # J_l(q u) q du; in the palm frame by R_parent of that
        Jl = so3.left_jacobian(q[:, i, None] * u)  # (B, 3, 3)
        R_parent = s.R[:, i - 1] if i > 0 else np.broadcast_to(R_base, (B, 3, 3))
        omega = R_parent @ Jl @ (q[:, i, None, None] * du_da)  # (B, 3, 3): d rotvec / da
        lever = point - s.o[:, i]
        # d tip = omega_vec x lever for each column of omega
        d_axes[:, :, i, :] = -np.einsum("bij,bjk->bik", so3.skew(lever), omega)
    return {"lengths": d_len, "base_pos": d_base, "axes": d_axes}


def tip_jacobian_derivatives(f: Finger, q: np.ndarray, axes_raw: np.ndarray,
                             offset_local: np.ndarray) -> dict[str, np.ndarray]:
    """Second-order kinematics: derivatives of the contact-point Jacobian J (B, 3, k), with
    J_j = w_j x (p - o_j) for the point p = tip + R_tip u, with respect to the joint angles
    ``q`` (B, 3, k, k), the link lengths ``l`` (B, 3, k, k), the unnormalised axes ``a``
    (B, 3, k, k, 3) and the offset ``u`` (B, 3, k, 3). Uncoupled joints (synthesis).

    Joint m turns everything beyond it: dw_j/dq_m = w_m x w_j and do_j/dq_m = w_m x (o_j - o_m)
    for m < j, dp/dq_m = w_m x (p - o_m). A length l_n moves o_j (n < j) and p along link n.
    An axis a_n turns the chain beyond joint n by the world rotation-vector derivative omega_n
    (as in :func:`morphology_jacobians`) and changes w_n itself by R_{n-1} du_n/da_n.
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    s = finger_fk(f, q, joint_angles=True)
    B, k = q.shape
    p = tip_point(s, offset_local)
    w, o = s.w, s.o
    lever = p[:, None, :] - o  # (B, k, 3): p - o_j
    # pair arrays are indexed [b, j, m]: the Jacobian column j and the moving joint m (or
    # length, or axis, n); "later" marks m < j, the joints beyond which column j's frame sits
    later = np.tri(k, k, -1, dtype=bool)[None, :, :, None]
    zero = np.zeros(())
    w_j, w_m = w[:, :, None, :], w[:, None, :, :]
    lever_j = lever[:, :, None, :]
    # --- joint angles
    dp = so3.cross(w, lever)[:, None, :, :]  # dp/dq_m
    dw = np.where(later, so3.cross(w_m, w_j), zero)
    do = np.where(later, so3.cross(w_m, o[:, :, None, :] - o[:, None, :, :]), zero)
    dq = (so3.cross(dw, lever_j) + so3.cross(w_j, dp - do)).transpose(0, 3, 1, 2)
    # --- lengths
    d_link = s.R[:, :, :, 0][:, None, :, :]  # (B, 1, k, 3) direction of each link
    dl = so3.cross(w_j, d_link - np.where(later, d_link, zero)).transpose(0, 3, 1, 2)
    # --- axes: omega[:, n, :, c] turns the chain beyond joint n per component c of a_n
    R_base = finger_constants(f).R_base
    omega = np.empty((B, k, 3, 3))
    dw_n = np.empty((B, k, 3, 3))
    for n in range(k):
        a = axes_raw[n]
        na = np.linalg.norm(a)
        u = a / na
        du_da = (np.eye(3) - np.outer(u, u)) / na
        R_parent = s.R[:, n - 1] if n > 0 else np.broadcast_to(R_base, (B, 3, 3))
        Jl = so3.left_jacobian(q[:, n, None] * u)
        omega[:, n] = R_parent @ Jl @ (q[:, n, None, None] * du_da)
        dw_n[:, n] = R_parent @ du_da  # d w_n / d a_n
    om = omega.transpose(0, 1, 3, 2)[:, None]  # (B, 1, n, c, 3)
    dp = so3.cross(om, lever[:, None, :, None, :])  # (B, 1, n, c, 3)
    own = np.eye(k, dtype=bool)[None, :, :, None, None]
    dw = np.where(later[..., None], so3.cross(om, w[:, :, None, None, :]),
                  np.where(own, dw_n.transpose(0, 1, 3, 2)[:, None], zero))
    do = np.where(later[..., None],
                  so3.cross(om, (o[:, :, None, :] - o[:, None, :, :])[:, :, :, None, :]), zero)
    da = (so3.cross(dw, lever[:, :, None, None, :])
          + so3.cross(w[:, :, None, None, :], dp - do)).transpose(0, 4, 1, 2, 3)
    # --- offset on the fingertip
    du = np.zeros((B, 3, k, 3))
    for j in range(k):
        du[:, :, j, :] = np.einsum("bij,bjc->bic", so3.skew(w[:, j]), s.R_tip)
    # contiguous, as consumers' einsum kernels (and so their sums' rounding) follow the layout
    return {"q": np.ascontiguousarray(dq), "l": np.ascontiguousarray(dl),
            "a": np.ascontiguousarray(da), "u": du}


def link_point_jacobians(f: Finger, q: np.ndarray, axes_raw: np.ndarray, link: int,
                         points: np.ndarray, along: np.ndarray,
                         state: ChainState | None = None) -> dict[str, np.ndarray]:
    """Derivatives of points (B, 3, palm frame) rigidly attached to link ``link`` (the tip
    sphere is the last link with along = 1): ``q`` (B, 3, k), ``b`` (B, 3, 3), ``l``
    (B, 3, k), ``a`` (B, 3, k, 3). ``along`` (B,) is where the point sits along its own link
    as a fraction of its length (the link's own length moves it by that fraction).
    Uncoupled joints (synthesis); ``state`` is the chain at q when already computed."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    s = state if state is not None else finger_fk(f, q, joint_angles=True)
    B, k = q.shape
    P = np.asarray(points, dtype=float)
    dq = np.zeros((B, 3, k))
    dl = np.zeros((B, 3, k))
    da = np.zeros((B, 3, k, 3))
    R_base = finger_constants(f).R_base
    for j in range(link + 1):
        dq[:, :, j] = so3.cross(s.w[:, j], P - s.o[:, j])
        d_j = s.R[:, j, :, 0]
        dl[:, :, j] = d_j if j < link else np.asarray(along)[:, None] * d_j
        a = axes_raw[j]
        na = np.linalg.norm(a)
        u = a / na
        du_da = (np.eye(3) - np.outer(u, u)) / na
        R_parent = s.R[:, j - 1] if j > 0 else np.broadcast_to(R_base, (B, 3, 3))
        omega = R_parent @ so3.left_jacobian(q[:, j, None] * u) @ (q[:, j, None, None] * du_da)
        da[:, :, j, :] = -np.einsum("bij,bjk->bik", so3.skew(P - s.o[:, j]), omega)
    return {"q": dq, "b": np.broadcast_to(np.eye(3), (B, 3, 3)).copy(), "l": dl, "a": da}
