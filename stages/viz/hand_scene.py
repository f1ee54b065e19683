"""The hand and the object over time as a Foxglove scene: each link is a box and each
fingertip a sphere, placed in its link's frame; the link frames move by FrameTransforms on
``/tf``. The object, its contact points and the contact forces are in the world frame. With
``joints`` (names, speeds (T, nq), torques (T, nq)) the joint states go on ``/joint_states``
too."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from stages.geometry import so3
from stages.hands.kinematics import finger_fk
from stages.viz import scene as fx


def write_scene(path: Path, hand: Any, q: np.ndarray, t: np.ndarray, shape: Any,
                object_pos: np.ndarray, object_quat: np.ndarray, contacts: np.ndarray,
                forces: np.ndarray, c: np.ndarray, base_p: np.ndarray, base_q: np.ndarray,
                force_length: float, joints: tuple | None = None) -> int:
    """``force_length``: metres of arrow per newton."""
    verts, faces = fx.surface_mesh(shape, 16)
    chains = [finger_fk(f, q[:, s]) for f, s in zip(hand.fingers, hand.q_slices())]
    with fx.SceneWriter(path) as w:
        for k, tk in enumerate(np.asarray(t, dtype=float)):
            tfs = [fx.transform(tk, "world", "palm", base_p, base_q)]
            ents = [fx.entity("object", tk, triangles=[
                fx.triangles(verts, faces, object_pos[k], object_quat[k], (0.8, 0.6, 0.3, 0.8))])]
            for i, (f, st) in enumerate(zip(hand.fingers, chains)):
                for j in range(f.joints):
                    name = f"{f.name}_link{j}"
                    tfs.append(fx.transform(tk, "palm", name, st.o[k, j],
                                            so3.from_matrix(st.R[k, j])))
                    L = float(f.lengths[j])
                    prims = {"cubes": [fx.cube([0.5 * L, 0, 0], [L, 2 * f.link_radius,
                                                                  2 * f.link_radius],
                                               (0.25, 0.35, 0.8, 1.0))]}
                    if j == f.joints - 1:
                        prims["spheres"] = [fx.sphere([L, 0, 0], 2 * f.tip_radius,
                                                      (0.25, 0.35, 0.8, 0.9))]
                    ents.append(fx.entity(name, tk, frame_id=name, **prims))
            arrows, spheres = [], []
            for j in range(contacts.shape[1]):
                on = c[k, j] > 0.5
                spheres.append(fx.sphere(contacts[k, j], 0.004, (0.9, 0.1, 0.1, 1.0) if on
                                         else (0.6, 0.6, 0.6, 0.6)))
                a = fx.arrow(contacts[k, j], force_length * forces[k, j] * c[k, j],
                             (0.1, 0.7, 0.2, 1.0))
                if a is not None:
                    arrows.append(a)
            ents.append(fx.entity("contacts", tk, spheres=spheres, arrows=arrows))
            w.transforms(tk, tfs)
            if joints is not None:
                w.joints(tk, joints[0], q[k], joints[1][k], joints[2][k])
            w.frame(tk, ents)
        return w.count
