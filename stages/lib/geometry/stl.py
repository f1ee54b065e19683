"""Binary STL files: written from and read back to an indexed triangle mesh, and the checks a
printer's slicer makes of them (closed, consistently wound, outward)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

_RECORD = np.dtype([("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])


def write_stl(path: Path, vertices: np.ndarray, triangles: np.ndarray, name: str = "") -> None:
    """Triangles (M, 3) of vertices (N, 3) as binary STL, each with its unit normal."""
    v = np.asarray(vertices, float)[np.asarray(triangles, np.int64)]
    n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    rec = np.zeros(len(v), _RECORD)
    rec["normal"] = np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)
    rec["v"] = v
    header = f"handdesign {name}".encode()[:80].ljust(80, b" ")
    with open(path, "wb") as fh:
        fh.write(header)
        fh.write(np.uint32(len(rec)).tobytes())
        fh.write(rec.tobytes())


def read_stl(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """A binary STL as (vertices (N, 3), triangles (M, 3)), with the corners that are the same
    point (bit for bit, as the writer gives them) merged into one vertex."""
    data = Path(path).read_bytes()
    count = int(np.frombuffer(data, "<u4", 1, 80)[0])
    if len(data) != 84 + count * _RECORD.itemsize:
        raise ValueError(f"{path}: not a binary STL of {count} triangles")
    rec = np.frombuffer(data, _RECORD, count, 84)
    corners = rec["v"].reshape(-1, 3).astype(float)
    vertices, index = np.unique(corners, axis=0, return_inverse=True)
    return vertices, index.reshape(-1, 3)


def closed_and_oriented(triangles: np.ndarray) -> bool:
    """Every edge is shared by exactly two triangles that run along it in opposite directions
    (a closed two-manifold surface, consistently wound), and no triangle is degenerate."""
    t = np.asarray(triangles, np.int64)
    if len(t) == 0 or np.any((t[:, 0] == t[:, 1]) | (t[:, 1] == t[:, 2]) | (t[:, 0] == t[:, 2])):
        return False
    directed = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    # each directed edge once, and its reverse present once
    uniq, counts = np.unique(directed, axis=0, return_counts=True)
    if np.any(counts != 1):
        return False
    forward = {(a, b) for a, b in uniq.tolist()}
    return all((b, a) in forward for a, b in uniq.tolist())


def vertex_manifold(triangles: np.ndarray) -> bool:
    """Around every vertex of a closed, oriented mesh (:func:`closed_and_oriented`) its
    triangles form one fan: no two sheets of the surface touch at a single point."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    t = np.asarray(triangles, np.int64)
    M = len(t)
    corner = np.arange(3 * M).reshape(M, 3)  # corner (triangle, local vertex)
    # directed edge (a, b) of triangle k: its corners at a and b
    a, b = t.reshape(-1), t[:, [1, 2, 0]].reshape(-1)
    ca, cb = corner.reshape(-1), corner[:, [1, 2, 0]].reshape(-1)
    key = a * (t.max() + 1) + b
    rev = b * (t.max() + 1) + a
    order = np.argsort(key)
    mate = order[np.searchsorted(key[order], rev)]  # the opposite directed edge
    # across an edge the two triangles' corners at each of its ends are one fan
    i = np.concatenate([ca, cb])
    j = np.concatenate([cb[mate], ca[mate]])
    g = coo_matrix((np.ones(len(i)), (i, j)), shape=(3 * M, 3 * M))
    n = connected_components(g, directed=False)[0]
    return int(n) == len(np.unique(t))
