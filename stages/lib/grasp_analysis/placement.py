"""Where the palm goes when a task does not say (``task.base: auto``, the default).

The candidates face the object's start centre from a fixed distance: from below (as the
catalogue's hands hold their objects) and from the four sides. A palm never stands below a
table's plane. Given contacts choose the side their mean outward normal points to (the palm
faces the contacts); chosen contacts (``task.contacts: auto``) take the first side, in the
order below, whose grasp has force closure, or the one with the largest epsilon.
"""
from __future__ import annotations

from typing import Any, Iterable

import numpy as np

from stages.lib.geometry import so3

#: from the object's start centre to the palm frame (m), and the palm disc's radius (m)
DISTANCE = 0.12
RADIUS = 0.05
#: the sides, in the order they are tried, with the palm frame's roll, pitch, yaw (deg); the
#: palm's z axis points at the object
SIDES: tuple[tuple[str, tuple[float, float, float]], ...] = (
    ("below", (0.0, 0.0, 0.0)), ("-y", (-90.0, 0.0, 0.0)), ("+y", (90.0, 0.0, 0.0)),
    ("-x", (0.0, 90.0, 0.0)), ("+x", (0.0, -90.0, 0.0)))


def palm_normal(rpy_deg: Iterable[float]) -> np.ndarray:
    """The palm frame's z axis in the world."""
    return so3.rotate(so3.from_rpy(np.radians(np.asarray(list(rpy_deg), dtype=float))),
                      np.array([0.0, 0.0, 1.0]))


def candidates(task: dict) -> list[tuple[str, dict]]:
    """Every side's base for the task, in order, those below a table's plane left out."""
    centre = np.asarray(task["start"]["pos"], dtype=float)
    table = task.get("table")
    out = []
    for name, rpy in SIDES:
        pos = centre - DISTANCE * palm_normal(rpy)
        if table is not None and pos[2] < float(table["height"]):
            continue
        out.append((name, {"pos": [round(float(v), 9) for v in pos], "rpy_deg": list(rpy),
                           "radius": RADIUS}))
    return out


def facing(task: dict, normals_world: np.ndarray) -> tuple[str, dict]:
    """The side the given contacts' mean outward normal points to (the first candidate where
    the normals cancel out)."""
    options = candidates(task)
    mean = np.asarray(normals_world, dtype=float).reshape(-1, 3).mean(axis=0)
    if np.linalg.norm(mean) < 1e-6:
        return options[0]
    # the palm stands where the normals point: opposite its own z axis
    score = [float(-palm_normal(b["rpy_deg"]) @ mean) for _, b in options]
    return options[int(np.argmax(score))]


def first_closing(tried: list[tuple[str, dict, float, Any]]) -> int:
    """Index of the side to keep among ``(side, base, epsilon, choice)`` tried in order: the
    first with force closure, else the largest epsilon."""
    for i, (_, _, eps, _) in enumerate(tried):
        if eps > 0.0:
            return i
    return int(np.argmax([eps for _, _, eps, _ in tried]))
