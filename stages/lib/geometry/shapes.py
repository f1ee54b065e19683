"""Object shapes in the object frame (origin at the centre of mass).

Each shape answers, for points ``p`` of shape (..., 3) in the object frame,
:meth:`Shape.project` -> ``(closest, normal, signed_distance)``: the closest surface point,
the outward unit normal there, and the signed distance (negative inside). All vectorised.
Mass properties come from the shape and a density (:meth:`Shape.mass_properties`).
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

_TINY = 1e-12


def _unit(v: np.ndarray, fallback: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    ok = n > _TINY
    return np.where(ok, v / np.where(ok, n, 1.0), fallback), n[..., 0]


class Shape(ABC):
    kind = "shape"

    @abstractmethod
    def project(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ...

    def signed_distance(self, p: np.ndarray) -> np.ndarray:
        return self.project(p)[2]

    @abstractmethod
    def normal_jacobian(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The outward normal n(p) of :meth:`project` (the gradient of the signed distance)
        and its derivative dn/dp (..., 3, 3), the Hessian of the signed distance."""
        ...

    def surface(self, p: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`project` and the normal's derivative together (closest, normal, signed
        distance, dn/dp); shapes whose projection is iterative share it between the two."""
        x, _, d = self.project(p)
        n, J = self.normal_jacobian(p)
        return x, n, d, J

    @abstractmethod
    def volume(self) -> float:
        ...

    @abstractmethod
    def unit_inertia(self) -> np.ndarray:
        """Inertia (3x3, object frame, about the centre of mass) per unit mass."""
        ...

    def mass_properties(self, density: float) -> tuple[float, np.ndarray]:
        m = density * self.volume()
        return m, m * self.unit_inertia()

    @abstractmethod
    def bounding_radius(self) -> float:
        """Largest distance from the centre of mass to the surface."""
        ...

    def describe(self) -> dict[str, Any]:
        return {"kind": self.kind}


@dataclass
class Sphere(Shape):
    radius: float
    kind = "sphere"

    def project(self, p):
        p = np.asarray(p, dtype=float)
        n, d = _unit(p, np.array([0.0, 0.0, 1.0]))
        return self.radius * n, n, d - self.radius

    def normal_jacobian(self, p):
        p = np.asarray(p, dtype=float)
        n, d = _unit(p, np.array([0.0, 0.0, 1.0]))
        return n, _tangent(n) / np.maximum(d, _TINY)[..., None, None]

    def volume(self):
        return 4.0 / 3.0 * np.pi * self.radius**3

    def unit_inertia(self):
        return 0.4 * self.radius**2 * np.eye(3)

    def bounding_radius(self):
        return self.radius

    def describe(self):
        return {"kind": self.kind, "radius": self.radius}


@dataclass
class Box(Shape):
    half_extents: np.ndarray
    kind = "box"

    def __post_init__(self):
        self.half_extents = np.asarray(self.half_extents, dtype=float)

    def project(self, p):
        p = np.asarray(p, dtype=float)
        h = self.half_extents
        q = np.clip(p, -h, h)
        # outside: the clamped point, normal along p - q; a point a rounding error outside a
        # face counts as on it (p - q has no direction then)
        n_out, d_out = _unit(p - q, np.array([0.0, 0.0, 1.0]))
        outside = np.any(np.abs(p) > h, axis=-1) & (d_out > _TINY)
        # inside or on the surface: the nearest face
        gap = h - np.abs(p)
        k = np.argmin(gap, axis=-1)
        sgn = np.where(np.take_along_axis(p, k[..., None], -1)[..., 0] < 0, -1.0, 1.0)
        n_in = np.zeros(p.shape)
        np.put_along_axis(n_in, k[..., None], sgn[..., None], axis=-1)
        c_in = p.copy()
        np.put_along_axis(c_in, k[..., None], (sgn * h[k])[..., None], axis=-1)
        d_in = -np.take_along_axis(gap, k[..., None], -1)[..., 0]
        o = outside[..., None]
        return (np.where(o, q, c_in), np.where(o, n_out, n_in),
                np.where(outside, d_out, d_in))

    def normal_jacobian(self, p):
        p = np.asarray(p, dtype=float)
        h = self.half_extents
        _, n, _ = self.project(p)
        dist = np.linalg.norm(p - np.clip(p, -h, h), axis=-1)
        outside = np.any(np.abs(p) > h, axis=-1) & (dist > _TINY)
        free = (np.abs(p) > h).astype(float)  # the clamped coordinates move the witness
        J = _tangent(n) * free[..., None, :] / np.maximum(dist, _TINY)[..., None, None]
        return n, np.where(outside[..., None, None], J, 0.0)  # inside: a flat face

    def volume(self):
        return float(np.prod(2 * self.half_extents))

    def unit_inertia(self):
        a, b, c = self.half_extents**2
        return np.diag([b + c, a + c, a + b]) / 3.0

    def bounding_radius(self):
        return float(np.linalg.norm(self.half_extents))

    def describe(self):
        return {"kind": self.kind, "half_extents": self.half_extents.tolist()}


@dataclass
class Cylinder(Shape):
    """Axis along object z, from -half_height to +half_height."""

    radius: float
    half_height: float
    kind = "cylinder"

    def project(self, p):
        p = np.asarray(p, dtype=float)
        r, h = self.radius, self.half_height
        radial, rho = _unit(np.concatenate([p[..., :2], np.zeros(p.shape[:-1] + (1,))], -1),
                            np.array([1.0, 0.0, 0.0]))
        z = p[..., 2]
        zs = np.where(z < 0, -1.0, 1.0)
        # outside: clamp in the (rho, z) half plane
        c_out = radial * np.minimum(rho, r)[..., None]
        c_out[..., 2] = np.clip(z, -h, h)
        n_out, d_out = _unit(p - c_out, np.array([0.0, 0.0, 1.0]))
        outside = ((rho > r) | (np.abs(z) > h)) & (d_out > _TINY)
        # inside: nearer of the side and the cap
        side = (r - rho) <= (h - np.abs(z))
        c_side = radial * r
        c_side[..., 2] = z
        c_cap = p.copy()
        c_cap[..., 2] = zs * h
        axis_z = np.zeros(p.shape)
        axis_z[..., 2] = zs
        c_in = np.where(side[..., None], c_side, c_cap)
        n_in = np.where(side[..., None], radial, axis_z)
        d_in = -np.minimum(r - rho, h - np.abs(z))
        o = outside[..., None]
        return (np.where(o, c_out, c_in), np.where(o, n_out, n_in),
                np.where(outside, d_out, d_in))

    def normal_jacobian(self, p):
        p = np.asarray(p, dtype=float)
        r, h = self.radius, self.half_height
        x, n, _ = self.project(p)
        radial, rho = _unit(np.concatenate([p[..., :2], np.zeros(p.shape[:-1] + (1,))], -1),
                            np.array([1.0, 0.0, 0.0]))
        z = p[..., 2]
        Pxy = np.diag([1.0, 1.0, 0.0])
        d_radial = (Pxy - radial[..., :, None] * radial[..., None, :]) / np.maximum(
            rho, _TINY)[..., None, None]
        gap = np.linalg.norm(p - np.where(((rho > r) | (np.abs(z) > h))[..., None], x, p),
                             axis=-1)
        out = gap > _TINY
        side_out = (rho > r) & (np.abs(z) <= h) & out
        rim = (rho > r) & (np.abs(z) > h) & out
        side_in = ~out & ((r - np.minimum(rho, r)) <= (h - np.minimum(np.abs(z), h)))
        v = p - x
        dv = np.eye(3) - r * d_radial
        J_rim = _tangent(n) @ dv / np.maximum(np.linalg.norm(v, axis=-1), _TINY)[..., None, None]
        J = np.where((side_out | side_in)[..., None, None], d_radial, 0.0)
        return n, np.where(rim[..., None, None], J_rim, J)

    def volume(self):
        return np.pi * self.radius**2 * 2 * self.half_height

    def unit_inertia(self):
        r2, L2 = self.radius**2, (2 * self.half_height) ** 2
        return np.diag([(3 * r2 + L2) / 12, (3 * r2 + L2) / 12, r2 / 2])

    def bounding_radius(self):
        return float(np.hypot(self.radius, self.half_height))

    def describe(self):
        return {"kind": self.kind, "radius": self.radius, "half_height": self.half_height}


@dataclass
class Capsule(Shape):
    """A pencil: the segment from -half_height to +half_height on object z, swept by radius."""

    radius: float
    half_height: float
    kind = "capsule"

    def project(self, p):
        p = np.asarray(p, dtype=float)
        c = np.zeros(p.shape)
        c[..., 2] = np.clip(p[..., 2], -self.half_height, self.half_height)
        n, d = _unit(p - c, np.array([1.0, 0.0, 0.0]))
        return c + self.radius * n, n, d - self.radius

    def normal_jacobian(self, p):
        p = np.asarray(p, dtype=float)
        c = np.zeros(p.shape)
        c[..., 2] = np.clip(p[..., 2], -self.half_height, self.half_height)
        n, d = _unit(p - c, np.array([1.0, 0.0, 0.0]))
        along = (np.abs(p[..., 2]) < self.half_height).astype(float)
        dv = np.eye(3) - along[..., None, None] * np.diag([0.0, 0.0, 1.0])
        return n, _tangent(n) @ dv / np.maximum(d, _TINY)[..., None, None]

    def volume(self):
        r, h = self.radius, self.half_height
        return np.pi * r**2 * 2 * h + 4.0 / 3.0 * np.pi * r**3

    def unit_inertia(self):
        r, h = self.radius, self.half_height
        mc = np.pi * r**2 * 2 * h  # cylinder and spheres, per unit density
        ms = 4.0 / 3.0 * np.pi * r**3
        izz = mc * r**2 / 2 + ms * 2 * r**2 / 5
        # each hemisphere about its own centre of mass, moved by h + 3r/8
        ixx = mc * ((2 * h) ** 2 / 12 + r**2 / 4) + ms * (2 * r**2 / 5 + h**2 + 3 * h * r / 4)
        return np.diag([ixx, ixx, izz]) / (mc + ms)

    def bounding_radius(self):
        return self.half_height + self.radius

    def describe(self):
        return {"kind": self.kind, "radius": self.radius, "half_height": self.half_height}


def _tangent(n: np.ndarray) -> np.ndarray:
    """I - n n^T, batched."""
    return np.eye(3) - n[..., :, None] * n[..., None, :]


def _ellipsoid_project(p: np.ndarray, e: np.ndarray, iters: int = 100, with_den: bool = False):
    """Closest point on the ellipsoid sum (x_i/e_i)^2 = 1 (axis-aligned, centred).

    The closest point is x_i = e_i^2 y_i / (t + e_i^2) with t the root of
    F(t) = sum (e_i y_i / (t + e_i^2))^2 - 1 on t > -min(e)^2, where F decreases. The root is
    sought in s = t + min(e)^2 > 0 so that the shortest axis' denominator is s itself, exact
    even when s is tiny (interior points near the medial disc); safeguarded Newton, vectorised.
    A zero coordinate along the shortest axis is nudged so that F keeps its pole at s = 0.
    """
    p = np.asarray(p, dtype=float)
    e = np.asarray(e, dtype=float)
    scale = float(np.max(e))
    y = np.maximum(np.abs(p), 1e-12 * scale)
    e2 = e * e
    shift = e2 - np.min(e2)  # denominators are s + shift
    lo = np.zeros(p.shape[:-1])
    hi = np.linalg.norm(y * e, axis=-1) + np.min(e2)
    s = 0.5 * hi
    for it in range(iters):
        den = s[..., None] + shift
        ratio = e * y / den
        F = np.sum(ratio**2, -1) - 1.0
        if it % 8 == 7 and np.all(np.abs(F) < 1e-15):
            break  # Newton has converged everywhere
        dF = -2.0 * np.sum(ratio**2 / den, -1)
        lo = np.where(F > 0, s, lo)
        hi = np.where(F <= 0, s, hi)
        sn = s - F / dF
        bad = ~((sn > lo) & (sn < hi))
        s = np.where(bad, 0.5 * (lo + hi), sn)
    x = e2 * y / (s[..., None] + shift)
    x = np.sign(np.where(p == 0, 1.0, p)) * x
    n, _ = _unit(x / e2, np.array([0.0, 0.0, 1.0]))
    inside = np.sum((p / e) ** 2, -1) < 1.0
    d = np.linalg.norm(p - x, axis=-1)
    if with_den:
        return x, n, np.where(inside, -d, d), s[..., None] + shift
    return x, n, np.where(inside, -d, d)


def _ellipsoid_surface(p: np.ndarray, e: np.ndarray):
    """dn/dp for the ellipsoid: x = a p with a_i = e_i^2/(t + e_i^2) and the constraint
    sum (x_i/e_i)^2 = 1 give dx/dp = diag(a) - u u^T / D, u = x/(t + e^2),
    D = sum x_i^2 / (e_i^2 (t + e_i^2)); then n = normalize(x / e^2)."""
    x, n, sd, den = _ellipsoid_project(p, e, with_den=True)
    e2 = e * e
    a = e2 / den
    u = x / den
    D = np.sum(x * x / (e2 * den), axis=-1)
    dx = a[..., :, None] * np.eye(3) - u[..., :, None] * u[..., None, :] / D[..., None, None]
    gvec = x / e2
    gnorm = np.linalg.norm(gvec, axis=-1)
    J = _tangent(n) @ (dx / e2[..., :, None]) / gnorm[..., None, None]
    return x, n, sd, J


@dataclass
class Ellipsoid(Shape):
    semi_axes: np.ndarray
    kind = "ellipsoid"

    def __post_init__(self):
        self.semi_axes = np.asarray(self.semi_axes, dtype=float)

    def project(self, p):
        return _ellipsoid_project(p, self.semi_axes)

    def normal_jacobian(self, p):
        return self.surface(p)[1::2]

    def surface(self, p):
        return _ellipsoid_surface(p, self.semi_axes)

    def volume(self):
        return 4.0 / 3.0 * np.pi * float(np.prod(self.semi_axes))

    def unit_inertia(self):
        a, b, c = self.semi_axes**2
        return np.diag([b + c, a + c, a + b]) / 5.0

    def bounding_radius(self):
        return float(np.max(self.semi_axes))

    def describe(self):
        return {"kind": self.kind, "semi_axes": self.semi_axes.tolist()}


@dataclass
class Egg(Shape):
    """The egg of 002 (eq. 5.6 ff.): below its equator a hemisphere of radius b, above it a
    half-spheroid with semi-axes (b, b, a) along the egg axis (object z). The egg's own origin
    C_o is the centre of the equator; the object frame sits at the centre of mass, so C_o is at
    ``offset`` (= -com, on the axis) in the object frame."""

    radius: float  # b
    top_semi_axis: float  # a
    kind = "egg"

    def __post_init__(self):
        a, b = self.top_semi_axis, self.radius
        # half-spheroid centroid at +3a/8, hemisphere at -3b/8, volumes in ratio a : b
        self.com_in_egg = np.array([0.0, 0.0, 3.0 * (a * a - b * b) / (8.0 * (a + b))])
        self.offset = -self.com_in_egg  # C_o in the object frame

    def to_egg(self, p):
        return np.asarray(p, dtype=float) - self.offset

    def project(self, p):
        q = self.to_egg(p)
        a, b = self.top_semi_axis, self.radius
        xe, ne, de = _ellipsoid_project(q, np.array([b, b, a]))
        n_s, rho = _unit(q, np.array([0.0, 0.0, -1.0]))
        xs, ds = b * n_s, rho - b
        top = (q[..., 2] >= 0)[..., None]
        x = np.where(top, xe, xs)
        return x + self.offset, np.where(top, ne, n_s), np.where(top[..., 0], de, ds)

    def normal_jacobian(self, p):
        return self.surface(p)[1::2]

    def surface(self, p):
        q = self.to_egg(p)
        a, b = self.top_semi_axis, self.radius
        xe, ne, de, Je = _ellipsoid_surface(q, np.array([b, b, a]))
        n_s, rho = _unit(q, np.array([0.0, 0.0, -1.0]))
        Js = _tangent(n_s) / np.maximum(rho, _TINY)[..., None, None]
        top = q[..., 2] >= 0
        x = np.where(top[..., None], xe, b * n_s) + self.offset
        return (x, np.where(top[..., None], ne, n_s), np.where(top, de, rho - b),
                np.where(top[..., None, None], Je, Js))

    def volume(self):
        a, b = self.top_semi_axis, self.radius
        return 2.0 / 3.0 * np.pi * b * b * (a + b)

    def unit_inertia(self):
        a, b = self.top_semi_axis, self.radius
        ve, vs = 2.0 / 3.0 * np.pi * b * b * a, 2.0 / 3.0 * np.pi * b**3
        # about C_o: half-spheroid (b, b, a) and hemisphere b, each half of its full body
        ixx = ve * (b * b + a * a) / 5 + vs * 2 * b * b / 5
        izz = ve * 2 * b * b / 5 + vs * 2 * b * b / 5
        v = ve + vs
        zc = self.com_in_egg[2]
        return np.diag([ixx / v - zc * zc, ixx / v - zc * zc, izz / v])

    def bounding_radius(self):
        return float(max(self.top_semi_axis - self.com_in_egg[2],
                         np.hypot(self.radius, self.com_in_egg[2]),
                         self.radius + self.com_in_egg[2]))

    def describe(self):
        return {"kind": self.kind, "radius": self.radius, "top_semi_axis": self.top_semi_axis,
                "origin_in_object": self.offset.tolist()}


def make_shape(obj: Mapping[str, Any]) -> Shape:
    """The shape an ``object`` config node describes (already validated)."""
    kind = obj["shape"]
    if kind == "sphere":
        return Sphere(float(obj["radius"]))
    if kind == "box":
        return Box(np.asarray(obj["half_extents"], dtype=float))
    if kind == "cylinder":
        return Cylinder(float(obj["radius"]), float(obj["half_height"]))
    if kind == "capsule":
        return Capsule(float(obj["radius"]), float(obj["half_height"]))
    if kind == "ellipsoid":
        return Ellipsoid(np.asarray(obj["semi_axes"], dtype=float))
    if kind == "egg":
        return Egg(float(obj["radius"]), float(obj["top_semi_axis"]))
    if kind == "mesh":
        from stages.lib.geometry.mesh import MeshShape

        return MeshShape.from_file(obj["mesh"], float(obj.get("mesh_scale", 1.0)))
    raise ValueError(f"unknown shape {kind!r}")


def mass_properties(obj: Mapping[str, Any], shape: Shape | None = None
                    ) -> tuple[float, np.ndarray]:
    """Mass (kg) and inertia (3x3, object frame) from the config: the shape and density,
    scaled to ``mass`` if given; an explicit ``inertia`` replaces the derived one."""
    shape = shape or make_shape(obj)
    mass, inertia = shape.mass_properties(float(obj["density"]))
    if obj.get("mass") is not None:
        inertia = inertia * (float(obj["mass"]) / mass)
        mass = float(obj["mass"])
    if obj.get("inertia") is not None:
        i = np.asarray(obj["inertia"], dtype=float)
        inertia = np.diag(i) if i.size == 3 else i.reshape(3, 3)
    return float(mass), inertia
