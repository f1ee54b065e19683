"""The object of a task: shape, mass and inertia, friction, gravity."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from stages.lib.geometry import so3
from stages.lib.geometry.shapes import Shape, make_shape, mass_properties

GRAVITY = 9.81


@dataclass
class ObjectModel:
    shape: Shape
    mass: float
    inertia: np.ndarray  # 3x3, object frame, about the centre of mass

    @classmethod
    def from_config(cls, obj: Mapping[str, Any]) -> "ObjectModel":
        shape = make_shape(obj)
        mass, inertia = mass_properties(obj, shape)
        return cls(shape, mass, inertia)


def hand_contact_count(task: Mapping[str, Any]) -> int:
    """How many fingertip contacts the task has: given, or ``n_contacts`` to be chosen."""
    if task.get("contacts") == "auto":
        return int(task.get("n_contacts") or 0)
    return len(task.get("contacts") or [])


def gravity_vector(task: Mapping[str, Any]) -> np.ndarray:
    return np.array([0.0, 0.0, -GRAVITY]) if task.get("gravity", True) else np.zeros(3)


def start_quat(start: Mapping[str, Any]) -> np.ndarray:
    """The start orientation (x, y, z, w) from ``quat`` or ``rpy_deg`` (identity if neither)."""
    if start.get("quat") is not None:
        return so3.normalize(np.asarray(start["quat"], dtype=float))
    if start.get("rpy_deg") is not None:
        return so3.from_rpy(np.radians(np.asarray(start["rpy_deg"], dtype=float)))
    return so3.identity()


def base_pose(base: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """The hand's palm frame in the world: position and quaternion."""
    return (np.asarray(base["pos"], dtype=float),
            so3.from_rpy(np.radians(np.asarray(base["rpy_deg"], dtype=float))))
