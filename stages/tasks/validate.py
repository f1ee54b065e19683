"""Geometric checks of a task before any computation (named in the DAG's validators)."""
from __future__ import annotations

import numpy as np
from omegaconf import DictConfig, OmegaConf

from pipeline.errors import ConfigError
from stages.geometry.shapes import make_shape

#: initial contacts must lie on the object surface within this distance (m)
SURFACE_TOL = 1e-3


def check_task(cfg: DictConfig) -> None:
    task = OmegaConf.to_container(cfg.task, resolve=True)
    obj = OmegaConf.to_container(cfg.object, resolve=True)
    try:
        shape = make_shape(obj)
    except (OSError, ValueError) as exc:
        raise ConfigError("object.mesh", f"cannot be read as a triangle mesh ({exc})",
                          obj.get("mesh")) from None
    for key in ("contacts", "environment_contacts"):
        pts = task.get(key) or []
        if not pts:
            continue
        d = shape.signed_distance(np.asarray(pts, dtype=float))
        for i, di in enumerate(np.atleast_1d(d)):
            if abs(di) > SURFACE_TOL:
                raise ConfigError(
                    f"task.{key}[{i}]",
                    f"must lie on the {obj['shape']} surface within {SURFACE_TOL * 1e3:g} mm "
                    f"(object frame); it is {di * 1e3:.2f} mm "
                    + ("outside" if di > 0 else "inside"), pts[i])
    if task.get("table") is not None:
        # the object must not start below the table
        from stages.tasks.model import start_quat
        from stages.geometry import so3

        env = np.asarray(task.get("environment_contacts") or [], dtype=float).reshape(-1, 3)
        if len(env):
            z = (np.asarray(task["start"]["pos"]) + so3.rotate(start_quat(task["start"]),
                                                             env))[:, 2]
            low = float(np.min(z - task["table"]["height"]))
            if low < -SURFACE_TOL:
                raise ConfigError("task.start.pos", "environment contacts start "
                                  f"{-low * 1e3:.2f} mm below the table", task["start"]["pos"])
