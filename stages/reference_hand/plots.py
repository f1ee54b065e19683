"""The reference hand at the task's first frame, with the object and the contacts it was
given (palm frame, mm)."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from stages.lib.hands.kinematics import hand_fk
from stages.lib.viz.hand_plot import MM, draw_hand, draw_object, frame_axes, pyplot
from stages.lib.geometry.mesh import surface_mesh


def first_frame(out: Path, hand: Any, q: np.ndarray, shape: Any, object_pos: np.ndarray,
                object_R: np.ndarray, contacts: np.ndarray, finger: np.ndarray,
                title: str) -> Any:
    """``object_pos``/``object_R`` and ``contacts`` (N, 3) in the palm frame (m); contact j
    is marked in the colour of its finger ``finger[j]``. Returns the axes (for tests)."""
    from matplotlib.lines import Line2D

    plt = pyplot()
    fig = plt.figure(figsize=(6.4, 5.6))
    ax = fig.add_subplot(1, 1, 1, projection="3d")
    draw_object(ax, shape, object_pos, object_R, resolution=18)
    draw_hand(ax, hand, q)
    for j, i in enumerate(finger):
        ax.scatter(*(MM * contacts[j]), s=30, marker="x", color=f"C{int(i)}",
                   depthshade=False)
    verts, _ = surface_mesh(shape, 14)
    frame_axes(ax, np.vstack([object_pos + verts @ object_R.T,
                              hand_fk(hand, q[None]).reshape(-1, 3), np.zeros((1, 3))]))
    handles = [Line2D([], [], color=f"C{j}", marker="o", ms=3, label=f.name)
               for j, f in enumerate(hand.fingers)]
    handles += [Line2D([], [], ls="", marker="x", color="k", label="contact (its finger's colour)"),
                Line2D([], [], ls="", marker="s", ms=4, color="k", label="fingertip centre"),
                Line2D([], [], ls="", marker=".", color="0.6", label="object surface")]
    ax.legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(-0.12, 1.0))
    ax.set_title(f"{title}: {hand.name} hand at t = 0 (palm frame)", fontsize=10)
    fig.subplots_adjust(left=0.0, right=0.95, bottom=0.04, top=0.93)
    fig.savefig(out, dpi=80)
    plt.close(fig)
    return ax
