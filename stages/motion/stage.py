"""Stage ``motion``: expand the task into goal poses at its time step.

Writes the goal path (``artifact.npz``: t, goal_pos, goal_quat, goal_mask, velocities and
accelerations, the ce target path), the object's mass properties in ``meta.json`` and a plot
of the path, so later stages read one agreed expansion of the task.
"""
from __future__ import annotations

from typing import Any

import numpy as np
from omegaconf import OmegaConf

from stages.lib.geometry import so3
from stages.motion.plots import goal_path
from stages.lib.tasks.model import ObjectModel, gravity_vector
from stages.lib.tasks.motion import expand


def run(ctx: Any) -> dict[str, Any]:
    task = OmegaConf.to_container(ctx.cfg.task, resolve=True)
    obj = OmegaConf.to_container(ctx.cfg.object, resolve=True)
    path = expand(task, float(ctx.cfg.profile.motion.dt_scale))
    model = ObjectModel.from_config(obj)
    ctx.save_arrays(**path.arrays(), goal_vel=path.velocity(), goal_acc=path.acceleration(),
                    goal_omega=path.angular_velocity(),
                    goal_omega_dot=path.angular_acceleration())
    ctx.meta.update(mass=model.mass, inertia=model.inertia.tolist(), mu=task["mu"],
                    gravity=gravity_vector(task).tolist(), shape=model.shape.describe(),
                    bounding_radius=model.shape.bounding_radius())
    goal_path(ctx.path("goal_path.png"), path, task["name"])
    steps = np.diff(path.pos, axis=0)
    rot = so3.quatdist(path.quat[:-1], path.quat[1:])
    return {
        "frames": int(len(path.t)),
        "dt": path.dt,
        "duration": float(path.t[-1]),
        "goal_frames": int(path.goal_mask.sum()),
        "path_length": float(np.linalg.norm(steps, axis=1).sum()),
        "rotation_deg": float(np.degrees(rot.sum())),
        "net_rotation_deg": float(np.degrees(so3.quatdist(path.quat[0], path.quat[-1]))),
        "net_translation": float(np.linalg.norm(path.pos[-1] - path.pos[0])),
        "peak_speed": float(np.linalg.norm(path.velocity(), axis=1).max()),
        "peak_acceleration": float(np.linalg.norm(path.acceleration(), axis=1).max()),
        "peak_angular_speed": float(np.linalg.norm(path.angular_velocity(), axis=1).max()),
        "mass": model.mass,
    }
