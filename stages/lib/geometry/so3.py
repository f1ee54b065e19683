"""Rotations as unit quaternions, scalar-last ``(x, y, z, w)`` like scipy, pinocchio and
Foxglove. Every function is vectorised over leading dimensions.

Rotation vectors (``exp``/``log``) give the regular local parameterisation used by the
optimisers: a step ``q <- exp(dr) * q`` stays regular through 180 degrees, unlike Euler angles.
"""
from __future__ import annotations

import math

import numpy as np

_SMALL = 1e-8


def normalize(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def identity(shape: tuple[int, ...] = ()) -> np.ndarray:
    q = np.zeros(shape + (4,))
    q[..., 3] = 1.0
    return q


def conj(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    return np.concatenate([-q[..., :3], q[..., 3:]], axis=-1)


def mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b (apply b, then a)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    av, aw = a[..., :3], a[..., 3:]
    bv, bw = b[..., :3], b[..., 3:]
    v = aw * bv + bw * av + cross(av, bv)
    w = aw * bw - np.sum(av * bv, axis=-1, keepdims=True)
    return np.concatenate([v, w], axis=-1)


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R(q) v."""
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    qv, qw = q[..., :3], q[..., 3:]
    t = 2.0 * cross(qv, v)
    return v + qw * t + cross(qv, t)


def to_matrix(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    m = np.empty(q.shape[:-1] + (3, 3))
    m[..., 0, 0] = 1 - 2 * (y * y + z * z)
    m[..., 0, 1] = 2 * (x * y - z * w)
    m[..., 0, 2] = 2 * (x * z + y * w)
    m[..., 1, 0] = 2 * (x * y + z * w)
    m[..., 1, 1] = 1 - 2 * (x * x + z * z)
    m[..., 1, 2] = 2 * (y * z - x * w)
    m[..., 2, 0] = 2 * (x * z - y * w)
    m[..., 2, 1] = 2 * (y * z + x * w)
    m[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return m


def from_matrix(m: np.ndarray) -> np.ndarray:
    """Rotation matrix to quaternion (Shepperd's method, stable for every rotation)."""
    m = np.asarray(m, dtype=float)
    if m.shape == (3, 3):
        return _from_matrix_one(m)
    tr = np.trace(m, axis1=-2, axis2=-1)
    d = np.stack([m[..., 0, 0], m[..., 1, 1], m[..., 2, 2], tr], axis=-1)
    k = np.argmax(d, axis=-1)
    q = np.empty(m.shape[:-2] + (4,))
    # case w largest
    s = np.sqrt(np.maximum(1 + tr, 1e-300)) * 2
    qw = np.stack([(m[..., 2, 1] - m[..., 1, 2]) / s, (m[..., 0, 2] - m[..., 2, 0]) / s,
                   (m[..., 1, 0] - m[..., 0, 1]) / s, 0.25 * s], axis=-1)
    cases = [qw]
    for i in range(3):
        j, l = (i + 1) % 3, (i + 2) % 3
        s = np.sqrt(np.maximum(1 + m[..., i, i] - m[..., j, j] - m[..., l, l], 1e-300)) * 2
        c = np.empty(m.shape[:-2] + (4,))
        c[..., i] = 0.25 * s
        c[..., j] = (m[..., j, i] + m[..., i, j]) / s
        c[..., l] = (m[..., l, i] + m[..., i, l]) / s
        c[..., 3] = (m[..., l, j] - m[..., j, l]) / s
        cases.append(c)
    idx = np.where(k == 3, 0, k + 1)
    stacked = np.stack(cases, axis=0)
    q = np.take_along_axis(stacked, idx[None, ..., None], axis=0)[0]
    return normalize(q)


def _from_matrix_one(m: np.ndarray) -> np.ndarray:
    """from_matrix for one matrix, in scalars: the batched form's array bookkeeping costs
    some 0.2 ms a call, which a controller running at every simulation step feels."""
    (a, b, c), (d, e, f), (g, h, i) = m.tolist()
    diag = [a, e, i, a + e + i]
    k = diag.index(max(diag))  # the batched form's case, ties included
    if k == 3:
        s = math.sqrt(max(1.0 + diag[3], 1e-300)) * 2
        q = [(h - f) / s, (c - g) / s, (d - b) / s, 0.25 * s]
    elif k == 0:
        s = math.sqrt(max(1.0 + a - e - i, 1e-300)) * 2
        q = [0.25 * s, (d + b) / s, (g + c) / s, (h - f) / s]
    elif k == 1:
        s = math.sqrt(max(1.0 + e - i - a, 1e-300)) * 2
        q = [(b + d) / s, 0.25 * s, (h + f) / s, (c - g) / s]
    else:
        s = math.sqrt(max(1.0 + i - a - e, 1e-300)) * 2
        q = [(c + g) / s, (f + h) / s, 0.25 * s, (d - b) / s]
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return np.array([q[0] / n, q[1] / n, q[2] / n, q[3] / n])


def exp(r: np.ndarray) -> np.ndarray:
    """Rotation vector (axis * angle, rad) to quaternion."""
    r = np.asarray(r, dtype=float)
    th = np.linalg.norm(r, axis=-1, keepdims=True)
    half = 0.5 * th
    # sin(th/2)/th, with its series near zero
    k = np.where(th > _SMALL, np.sin(half) / np.where(th > _SMALL, th, 1.0),
                 0.5 - th * th / 48.0)
    return np.concatenate([k * r, np.cos(half)], axis=-1)


def log(q: np.ndarray) -> np.ndarray:
    """Quaternion to rotation vector with angle in [0, pi] (the shorter way round)."""
    q = np.asarray(q, dtype=float)
    q = np.where(q[..., 3:] < 0, -q, q)
    v, w = q[..., :3], q[..., 3:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    th = 2.0 * np.arctan2(s, w)
    safe_w = np.where(np.abs(w) > _SMALL, w, 1.0)
    k = np.where(s > _SMALL, th / np.where(s > _SMALL, s, 1.0),
                 2.0 / safe_w * (1.0 - s * s / (3.0 * safe_w * safe_w)))
    return k * v


def quatdist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle (rad, in [0, pi]) of the rotation between two orientations; q and -q agree."""
    d = mul(conj(a), b)
    return 2.0 * np.arctan2(np.linalg.norm(d[..., :3], axis=-1), np.abs(d[..., 3]))


def slerp(a: np.ndarray, b: np.ndarray, s: np.ndarray | float) -> np.ndarray:
    """Spherical interpolation from a (s = 0) to b (s = 1), the shorter way."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    s = np.asarray(s, dtype=float)[..., None]
    return normalize(mul(exp(s * log(mul(b, conj(a)))), a))


def from_axis_angle(axis: np.ndarray, angle: np.ndarray | float) -> np.ndarray:
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    return exp(axis * np.asarray(angle, dtype=float)[..., None])


def from_rpy(rpy: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (rad) about the fixed x, y, z axes: R = Rz(yaw) Ry(pitch) Rx(roll),
    the URDF convention."""
    rpy = np.asarray(rpy, dtype=float)
    ex = from_axis_angle(np.array([1.0, 0, 0]), rpy[..., 0])
    ey = from_axis_angle(np.array([0, 1.0, 0]), rpy[..., 1])
    ez = from_axis_angle(np.array([0, 0, 1.0]), rpy[..., 2])
    return mul(ez, mul(ey, ex))


def to_rpy(q: np.ndarray) -> np.ndarray:
    """Inverse of :func:`from_rpy`. At pitch +-90 degrees (gimbal lock) only roll - yaw or
    roll + yaw is defined; roll is then taken as 0, which still reproduces the rotation."""
    m = to_matrix(q)
    pitch = np.arcsin(np.clip(-m[..., 2, 0], -1.0, 1.0))
    lock = np.abs(m[..., 2, 0]) > 1.0 - 1e-12
    roll = np.where(lock, 0.0, np.arctan2(m[..., 2, 1], m[..., 2, 2]))
    yaw = np.where(lock, np.arctan2(-m[..., 0, 1], m[..., 1, 1]),
                   np.arctan2(m[..., 1, 0], m[..., 0, 0]))
    return np.stack([roll, pitch, yaw], axis=-1)


def continuous(q: np.ndarray) -> np.ndarray:
    """Flip signs along a sequence (axis 0) so neighbours are in the same hemisphere."""
    q = np.array(q, dtype=float)
    for k in range(1, len(q)):
        if np.dot(q[k], q[k - 1]) < 0:
            q[k] = -q[k]
    return q


def angular_velocity(q: np.ndarray, dt: float) -> np.ndarray:
    """World-frame angular velocity of a quaternion sequence (T, 4), central differences
    inside, one-sided at the ends: omega_k = log(q_{k+1} q_{k-1}^*) / (2 dt)."""
    q = np.asarray(q, dtype=float)
    T = len(q)
    w = np.zeros((T, 3))
    if T < 2:
        return w
    w[1:-1] = log(mul(q[2:], conj(q[:-2]))) / (2 * dt)
    w[0] = log(mul(q[1], conj(q[0]))) / dt
    w[-1] = log(mul(q[-1], conj(q[-2]))) / dt
    return w


def angular_acceleration(q: np.ndarray, dt: float) -> np.ndarray:
    """World-frame angular acceleration: the derivative of :func:`angular_velocity`."""
    w = angular_velocity(q, dt)
    return np.gradient(w, dt, axis=0) if len(w) > 2 else np.zeros_like(w)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis, broadcasting; np.cross without its axis bookkeeping, which
    dominates for the small batches of the kinematics."""
    a = np.asarray(a)
    b = np.asarray(b)
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
                     a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def tangent_basis(n: np.ndarray) -> np.ndarray:
    """(..., 2, 3): two unit vectors orthogonal to each unit vector n (..., 3), and to each
    other (t2 = n x t1); the friction-cone tangents of a contact normal."""
    a = np.where(np.abs(n[..., :1]) < 0.9, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    t1 = cross(n, a)
    t1 /= np.linalg.norm(t1, axis=-1, keepdims=True)
    return np.stack([t1, cross(n, t1)], axis=-2)


def skew(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    m = np.zeros(v.shape[:-1] + (3, 3))
    m[..., 0, 1], m[..., 0, 2] = -v[..., 2], v[..., 1]
    m[..., 1, 0], m[..., 1, 2] = v[..., 2], -v[..., 0]
    m[..., 2, 0], m[..., 2, 1] = -v[..., 1], v[..., 0]
    return m


def perpendicular(n: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to n (deterministic)."""
    n = np.asarray(n, dtype=float)
    n = n / np.linalg.norm(n)
    a = np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 else np.array([0, 1.0, 0])
    u = a - np.dot(a, n) * n
    return u / np.linalg.norm(u)


def _jl_coeffs(th: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(1 - cos t)/t^2 and (t - sin t)/t^3, with their series near zero."""
    small = th < 1e-4
    ts = np.where(small, 1.0, th)
    a = np.where(small, 0.5 - th**2 / 24.0, (1.0 - np.cos(ts)) / ts**2)
    b = np.where(small, 1.0 / 6.0 - th**2 / 120.0, (ts - np.sin(ts)) / ts**3)
    return a, b


def left_jacobian(phi: np.ndarray) -> np.ndarray:
    """J_l(phi): exp(phi + d) = exp(J_l(phi) d) exp(phi) to first order (batched, (..., 3, 3))."""
    phi = np.asarray(phi, dtype=float)
    th = np.linalg.norm(phi, axis=-1)
    a, b = _jl_coeffs(th)
    K = skew(phi)
    return np.eye(3) + a[..., None, None] * K + b[..., None, None] * (K @ K)


def left_jacobian_inv(phi: np.ndarray) -> np.ndarray:
    """J_l(phi)^-1: log(exp(e) exp(phi)) = phi + J_l^-1(phi) e to first order."""
    phi = np.asarray(phi, dtype=float)
    th = np.linalg.norm(phi, axis=-1)
    small = th < 1e-4
    ts = np.where(small, 1.0, th)
    c = np.where(small, 1.0 / 12.0 + th**2 / 720.0,
                 1.0 / ts**2 - (1.0 + np.cos(ts)) / (2.0 * ts * np.sin(np.where(small, 1.0, ts))))
    K = skew(phi)
    return np.eye(3) - 0.5 * K + c[..., None, None] * (K @ K)
