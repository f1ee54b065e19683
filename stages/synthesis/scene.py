"""The designed hand at the keyframes as a Foxglove scene (world frame)."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from stages.geometry import so3
from stages.hands.kinematics import finger_fk
from stages.viz import scene as fx


def write_scene(path: Path, hand: Any, q: np.ndarray, P: Any, shape: Any, base_p: np.ndarray,
                base_q: np.ndarray) -> int:
    Rb = so3.to_matrix(base_q)
    verts, faces = fx.surface_mesh(shape, 16)
    with fx.SceneWriter(path) as w:
        for k in range(len(q)):
            t = float(P.times[k])
            op = Rb @ P.object_p[k] + base_p
            oq = so3.from_matrix(Rb @ P.object_R[k])
            ents = [fx.entity("object", t, triangles=[
                fx.triangles(verts, faces, op, oq, (0.8, 0.6, 0.3, 0.8))])]
            lines, spheres = [], []
            for j, (f, s) in enumerate(zip(hand.fingers, hand.q_slices())):
                st = finger_fk(f, q[k:k + 1, s])
                chain = np.vstack([st.o[0], st.tip[0]]) @ Rb.T + base_p
                lines.append(fx.line_strip(chain, (0.2, 0.3, 0.8, 1.0), 2 * f.link_radius))
                spheres.append(fx.sphere(chain[-1], 2 * f.tip_radius, (0.2, 0.3, 0.8, 0.8)))
                tgt = Rb @ P.targets[k, j] + base_p
                spheres.append(fx.sphere(tgt, 0.004, (0.9, 0.1, 0.1, 1.0)
                                         if P.c[k, j] > 0.5 else (0.6, 0.6, 0.6, 0.6)))
            ents.append(fx.entity("hand", t, lines=lines, spheres=spheres))
            w.frame(t, ents)
        return w.count
