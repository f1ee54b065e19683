"""The floating plan as a Foxglove scene: the object (its surface in the ``object`` frame, which
``/tf`` moves), its contacts and force arrows, the commanded path and the table."""
from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping

import numpy as np

from stages.lib.floating_model.problem import FloatingModel, FloatingState
from stages.lib.geometry.mesh import surface_mesh
from stages.lib.viz import scene as fx


def write_scene(path: Path, model: FloatingModel, s: FloatingState, t: np.ndarray,
                table: Mapping[str, Any] | None, goals: Mapping[str, np.ndarray]) -> int:
    verts, faces = surface_mesh(model.shape, 16)
    fmax = max(float(np.linalg.norm(s.f * s.c[..., None], axis=-1).max()), 1e-9)
    arrow_scale = 0.05 / fmax  # the largest force is drawn 5 cm long
    path_pts = goals["goal_pos"]
    with fx.SceneWriter(path) as w:
        for k in range(model.T):
            w.transforms(t[k], [fx.transform(t[k], "world", "object", s.p[k], s.q[k])])
            ents = [fx.entity("object", t[k], frame_id="object", triangles=[
                fx.triangles(verts, faces, (0.8, 0.6, 0.3, 0.8))])]
            spheres, arrows = [], []
            for j in range(model.N):
                on = s.c[k, j] > 0.5
                rgba = (0.1, 0.4, 0.9, 1.0) if not model.is_env[j] else (0.4, 0.4, 0.4, 1.0)
                spheres.append(fx.sphere(s.w[k, j], 0.006 if on else 0.003,
                                         rgba if on else (0.7, 0.7, 0.7, 0.5)))
                a = fx.arrow(s.w[k, j] - arrow_scale * s.c[k, j] * s.f[k, j],
                             arrow_scale * s.c[k, j] * s.f[k, j], (0.9, 0.1, 0.1, 1.0))
                if a is not None:
                    arrows.append(a)
            ents.append(fx.entity("contacts", t[k], spheres=spheres, arrows=arrows))
            ents.append(fx.entity("goal_path", t[k], lines=[
                fx.line_strip(path_pts, (0.2, 0.7, 0.2, 0.8))]))
            if table is not None:
                h = float(table["height"])
                ents.append(fx.entity("table", t[k], cubes=[
                    fx.cube([0.0, 0.0, h - 0.005], [0.4, 0.4, 0.01], (0.6, 0.6, 0.6, 0.5))]))
            w.frame(float(t[k]), ents)
        return w.count
