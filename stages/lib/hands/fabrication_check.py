"""The fabrication export checked against the hand model from the written files, by code
that does not share the parts' construction: each part's STL read back (closed, consistently
wound, a single fan of triangles about every vertex, one solid), each assembled part's placement recovered from its two files (the link
frame's and the palm frame's, corner for corner, by a least-squares rigid fit) and compared
with pinocchio's forward kinematics of the exported URDF, the assembled parts' intersections
outside the joints, and the mass of the solids and the hardware against the URDF's."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from stages.lib.geometry.mesh import mesh_mass_properties
from stages.lib.geometry.stl import closed_and_oriented, read_stl, vertex_manifold

#: the bars of the export (stage ``fabricate``)
FRAME_TOL = 1e-4  # m: an assembled part's frame against the URDF's link frame
OVERLAP_TOL = 1e-9  # m^3 (1 mm^3): two parts' shared volume outside the joints
MASS_TOL = 0.10  # the solids' and hardware's mass against the URDF's, relative


def corners(path: Path) -> np.ndarray:
    """A binary STL's triangle corners in file order (M, 3, 3), as written."""
    data = Path(path).read_bytes()
    count = int(np.frombuffer(data, "<u4", 1, 80)[0])
    rec = np.frombuffer(data, np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]),
                        count, 84)
    return rec["v"].astype(float)


def rigid_fit(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The 4x4 rigid transform T minimising |T a - b| over points a, b (K, 3) (Kabsch)."""
    ca, cb = a.mean(0), b.mean(0)
    U, _, Vt = np.linalg.svd((a - ca).T @ (b - cb))
    d = np.sign(np.linalg.det(Vt.T @ U.T))
    R = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, cb - R @ ca
    return T


def components(triangles: np.ndarray, n_vertices: int) -> int:
    """How many separate pieces a triangle mesh is (connected through shared vertices)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    t = np.asarray(triangles, np.int64)
    i = np.concatenate([t[:, 0], t[:, 1], t[:, 2]])
    j = np.concatenate([t[:, 1], t[:, 2], t[:, 0]])
    g = coo_matrix((np.ones(len(i)), (i, j)), shape=(n_vertices, n_vertices))
    return int(connected_components(g, directed=False)[0])


def urdf_link_poses(urdf: Path, q_joint: dict[str, float]
                    ) -> tuple[dict[str, np.ndarray], Any, Any]:
    """Every link frame (4x4, the root's frame) of the URDF at the named joint angles, by
    pinocchio; and the model and its data at those angles (the joints' placements)."""
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    q = pin.neutral(model)
    for name, angle in q_joint.items():
        q[model.joints[model.getJointId(name)].idx_q] = angle
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    out = {}
    for k, fr in enumerate(model.frames):
        if fr.type == pin.FrameType.BODY:
            out[fr.name] = data.oMf[k].homogeneous.copy()
    return out, model, data


@dataclass
class ExportCheck:
    parts: int = 0
    not_closed: list = field(default_factory=list)
    not_one_piece: list = field(default_factory=list)
    frame_error_max: float = 0.0  # m
    rotation_error_max_deg: float = 0.0
    overlap_outside_joints: float = 0.0  # m^3, the largest over pairs of parts
    overlapping: list = field(default_factory=list)  # [part, part, m^3]
    mass: float = 0.0  # kg: solids and hardware
    mass_solids: float = 0.0
    mass_urdf: float = 0.0

    @property
    def mass_ratio(self) -> float:
        return self.mass / self.mass_urdf if self.mass_urdf > 0 else float("nan")

    @property
    def ok(self) -> bool:
        return (not self.not_closed and not self.not_one_piece
                and self.frame_error_max <= FRAME_TOL
                and self.overlap_outside_joints <= OVERLAP_TOL
                and abs(self.mass_ratio - 1.0) <= MASS_TOL)

    def failures(self) -> list[str]:
        out = []
        if self.not_closed:
            out.append(f"not closed: {', '.join(self.not_closed)}")
        if self.not_one_piece:
            out.append(f"in several pieces: {', '.join(self.not_one_piece)}")
        if self.frame_error_max > FRAME_TOL:
            out.append(f"an assembled part is {self.frame_error_max * 1e3:.3f} mm off its URDF "
                       f"link frame (bar {FRAME_TOL * 1e3:.1f} mm)")
        if self.overlap_outside_joints > OVERLAP_TOL:
            a, b, v = max(self.overlapping, key=lambda x: x[2])
            out.append(f"{a} and {b} share {v * 1e9:.1f} mm^3 outside the joints")
        if abs(self.mass_ratio - 1.0) > MASS_TOL:
            out.append(f"the parts weigh {self.mass_ratio:.3f} of the URDF's mass (bar "
                       f"{MASS_TOL:.0%})")
        return out


def check_export(part_files: Sequence[tuple[str, str, Path, Path]], urdf: Path,
                 q_joint: dict[str, float], joints: Sequence[tuple[str, float]],
                 density: float, hardware_mass: float) -> ExportCheck:
    """``part_files``: (part, its URDF link, its STL in the link frame, its STL placed in the
    palm frame), millimetres; ``joints``: (the URDF joint, its lap's reach in m) whose
    neighbourhoods two parts may share; ``hardware_mass``: shafts and bearings (kg)."""
    import manifold3d as m3d

    res = ExportCheck(parts=len(part_files))
    poses, model, data = urdf_link_poses(urdf, q_joint)
    balls = [m3d.Manifold.sphere(r * 1e3, 48).translate(
        tuple(data.oMi[model.getJointId(name)].translation * 1e3)) for name, r in joints]
    near = m3d.Manifold.batch_boolean(balls, m3d.OpType.Add) if balls else None
    solids, volume = [], 0.0
    for name, link, local, placed in part_files:
        V, T = read_stl(placed)
        if not (closed_and_oriented(T) and vertex_manifold(T)):
            res.not_closed.append(name)
        if components(T, len(V)) != 1:
            res.not_one_piece.append(name)
        volume += mesh_mass_properties(V * 1e-3, T)[0]
        fit = rigid_fit(corners(local).reshape(-1, 3) * 1e-3,
                        corners(placed).reshape(-1, 3) * 1e-3)
        ref = poses[link]
        res.frame_error_max = max(res.frame_error_max,
                                  float(np.linalg.norm(fit[:3, 3] - ref[:3, 3])))
        cos = np.clip((np.trace(fit[:3, :3].T @ ref[:3, :3]) - 1.0) / 2.0, -1.0, 1.0)
        res.rotation_error_max_deg = max(res.rotation_error_max_deg, float(np.degrees(
            np.arccos(cos))))
        solids.append(m3d.Manifold(m3d.Mesh(vert_properties=V.astype(np.float32),
                                            tri_verts=T.astype(np.uint32))))
    for i in range(len(solids)):
        bi = solids[i].bounding_box()
        for j in range(i + 1, len(solids)):
            bj = solids[j].bounding_box()
            if any(bi[k + 3] < bj[k] or bj[k + 3] < bi[k] for k in range(3)):
                continue
            shared = solids[i] ^ solids[j]
            if near is not None:
                shared = shared - near
            v = shared.volume() * 1e-9
            if v > 0:
                res.overlapping.append([part_files[i][0], part_files[j][0], v])
                res.overlap_outside_joints = max(res.overlap_outside_joints, v)
    res.mass_solids = volume * density
    res.mass = res.mass_solids + hardware_mass
    res.mass_urdf = float(sum(I.mass for I in model.inertias))
    return res
