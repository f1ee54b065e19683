"""Triangle-mesh objects through open3d: closest points and signed distance from a
RaycastingScene, mass properties from the closed surface (divergence theorem)."""
from __future__ import annotations

import os
import sys
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Iterator

import numpy as np

from stages.lib.geometry.shapes import Shape


@contextmanager
def _quiet() -> Iterator[None]:
    """The C++ readers behind open3d print their complaints about a bad file straight to
    the process's stdout and stderr; the caller reports the failure in one line instead."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved + [null]:
            os.close(fd)


def mesh_mass_properties(vertices: np.ndarray, triangles: np.ndarray
                         ) -> tuple[float, np.ndarray, np.ndarray]:
    """Volume, centroid and unit-density second moment of a closed, outward-wound mesh.

    Each triangle (a, b, c) spans a signed tetrahedron with the origin; for it
    V = det[a b c] / 6 and  int x x^T dV = det/120 * A (I + 1 1^T) A^T  with A = [a b c].
    Returns (volume, centroid, inertia about the centroid per unit density).
    """
    A = vertices[triangles]  # (F, 3 vertices, 3 coords)
    det = np.einsum("fi,fi->f", A[:, 0], np.cross(A[:, 1], A[:, 2]))
    vol = det.sum() / 6.0
    centroid = (det[:, None] * A.sum(axis=1)).sum(axis=0) / (24.0 * vol)
    J = np.ones((3, 3)) + np.eye(3)
    C = np.einsum("f,fia,ij,fjb->ab", det, A, J, A) / 120.0  # int x x^T dV
    C = C - vol * np.outer(centroid, centroid)
    inertia = np.trace(C) * np.eye(3) - C
    return float(vol), centroid, inertia


@dataclass
class MeshShape(Shape):
    vertices: np.ndarray  # object frame (centroid at the origin)
    triangles: np.ndarray
    source: str = ""
    #: where the object frame's origin (the centroid) is in the file's coordinates (m)
    centroid_in_file: np.ndarray = field(default_factory=lambda: np.zeros(3))
    kind = "mesh"
    _scene: Any = field(default=None, repr=False)

    @classmethod
    def from_file(cls, name: str, scale: float = 1.0) -> "MeshShape":
        import open3d as o3d

        from pipeline.paths import resolve_file

        path = resolve_file(name)
        if path is None:
            raise FileNotFoundError(name)
        with _quiet():
            mesh = o3d.io.read_triangle_mesh(str(path))
        v = np.asarray(mesh.vertices, dtype=float) * scale
        f = np.asarray(mesh.triangles, dtype=np.int64)
        if len(f) == 0:
            raise ValueError(f"{path}: no triangles read from it")
        with np.errstate(divide="ignore", invalid="ignore"):  # an open surface: volume 0
            vol, c, _ = mesh_mass_properties(v, f)
        if not abs(vol) > 1e-12 * max(float(np.abs(v).max()), 1e-300) ** 3:
            raise ValueError(f"{path}: encloses no volume (not a closed surface)")
        if vol < 0:  # inward winding
            f = f[:, ::-1]
            vol, c, _ = mesh_mass_properties(v, f)
        return cls(v - c, f, str(path), c)

    @property
    def scene(self) -> Any:
        if self._scene is None:
            import open3d as o3d

            scene = o3d.t.geometry.RaycastingScene()
            scene.add_triangles(o3d.core.Tensor(self.vertices.astype(np.float32)),
                                o3d.core.Tensor(self.triangles.astype(np.uint32)))
            self._scene = scene
        return self._scene

    def project(self, p):
        import open3d as o3d

        p = np.asarray(p, dtype=float)
        flat = p.reshape(-1, 3).astype(np.float32)
        q = o3d.core.Tensor(flat)
        ans = self.scene.compute_closest_points(q)
        closest = ans["points"].numpy().astype(float)
        face_n = ans["primitive_normals"].numpy().astype(float)
        sd = self.scene.compute_signed_distance(q).numpy().astype(float)
        # the gradient of the signed distance: (p - x)/sd off the surface (it differs from the
        # face normal where the closest point is on an edge or a vertex), the face normal on it
        v = flat - closest
        away = np.abs(sd) > 1e-7
        normal = np.where(away[:, None], v / np.where(away, sd, 1.0)[:, None], face_n)
        normal /= np.linalg.norm(normal, axis=1, keepdims=True)
        shape = p.shape
        return closest.reshape(shape), normal.reshape(shape), sd.reshape(shape[:-1])

    def normal_jacobian(self, p):
        """Zero where the closest point is inside a face (a flat facet); where it is an edge
        or a vertex, the normal turns about that feature as about a point: (I - n n^T)/|sd|
        (exact for a vertex, the rotation part for an edge)."""
        import open3d as o3d

        p = np.asarray(p, dtype=float)
        x, n, sd = self.project(p)
        flat = p.reshape(-1, 3).astype(np.float32)
        face_n = self.scene.compute_closest_points(o3d.core.Tensor(flat))[
            "primitive_normals"].numpy().astype(float).reshape(p.shape)
        on_face = np.einsum("...i,...i->...", face_n, n) > 1 - 1e-9
        J = (np.eye(3) - n[..., :, None] * n[..., None, :]) / np.maximum(
            np.abs(sd), 1e-9)[..., None, None]
        return n, np.where(on_face[..., None, None], 0.0, J)

    def volume(self):
        return mesh_mass_properties(self.vertices, self.triangles)[0]

    def unit_inertia(self):
        vol, _, inertia = mesh_mass_properties(self.vertices, self.triangles)
        return inertia / vol

    def bounding_radius(self):
        return float(np.max(np.linalg.norm(self.vertices, axis=1)))

    def describe(self):
        return {"kind": self.kind, "mesh": self.source, "vertices": len(self.vertices),
                "triangles": len(self.triangles)}


def surface_mesh(shape: Any, resolution: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """A triangle mesh of a shape's surface: its own mesh, or a latitude-longitude grid of
    directions projected onto the surface (the shapes here are convex, so this is exact at the
    vertices)."""
    if getattr(shape, "kind", "") == "mesh":
        return shape.vertices, shape.triangles
    nlat, nlon = resolution, 2 * resolution
    lat = np.linspace(0, np.pi, nlat + 1)
    lon = np.linspace(0, 2 * np.pi, nlon, endpoint=False)
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    d = np.stack([np.sin(la) * np.cos(lo), np.sin(la) * np.sin(lo), np.cos(la)], axis=-1)
    far = 10.0 * shape.bounding_radius()
    verts = shape.project(d.reshape(-1, 3) * far)[0]
    idx = np.arange((nlat + 1) * nlon).reshape(nlat + 1, nlon)
    a, b = idx[:-1], np.roll(idx[:-1], -1, axis=1)
    c, e = idx[1:], np.roll(idx[1:], -1, axis=1)
    faces = np.concatenate([np.stack([a, c, b], -1).reshape(-1, 3),
                            np.stack([b, c, e], -1).reshape(-1, 3)])
    return verts, faces
