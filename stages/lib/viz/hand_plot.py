"""Matplotlib drawing of a hand and its object in the palm frame, in millimetres: the one
picture of a hand that synthesis (keyframes) and reference hands (first frame) share."""
from __future__ import annotations

from typing import Any

import numpy as np

from stages.lib.hands.kinematics import finger_fk
from stages.lib.viz.axes3d import MM, frame_axes, pyplot  # noqa: F401  (the drawing's frame)
from stages.lib.geometry.mesh import surface_mesh


def draw_object(ax: Any, shape: Any, pos: np.ndarray, R: np.ndarray,
                resolution: int = 14) -> Any:
    """The object's surface as grey points, at ``pos`` (m) turned by ``R`` (palm frame)."""
    verts, _ = surface_mesh(shape, resolution)
    pts = MM * (pos + verts @ R.T)
    return ax.scatter(*pts.T, s=3, color="0.6", alpha=0.45, depthshade=False, label="object")


def draw_hand(ax: Any, hand: Any, q: np.ndarray) -> list[Any]:
    """Each finger as its chain of joints (dots) and fingertip centre (square), one colour
    per finger, labelled with the finger's name; returns the line artists."""
    lines = []
    for j, (f, s) in enumerate(zip(hand.fingers, hand.q_slices())):
        st = finger_fk(f, np.asarray(q, dtype=float)[None, s])
        chain = MM * np.vstack([st.o[0], st.tip[0]])
        line, = ax.plot(*chain.T, "-o", ms=2.5, lw=1.5, color=f"C{j}", label=f.name)
        ax.scatter(*chain[-1], s=14, marker="s", color=f"C{j}", depthshade=False)
        lines.append(line)
    return lines
