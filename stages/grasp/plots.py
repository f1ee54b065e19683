"""The closed grasp: the hand, its object and its contacts coloured by their pads' peak
pressure (palm frame, mm)."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from stages.lib.geometry.mesh import surface_mesh
from stages.lib.hands.kinematics import hand_fk
from stages.lib.viz.hand_plot import MM, draw_hand, draw_object, frame_axes, pyplot


def closed_grasp(out: Path, hand: Any, q: np.ndarray, shape: Any, pos: np.ndarray,
                 R: np.ndarray, points: np.ndarray, pressure: np.ndarray, title: str) -> Any:
    """Returns the axes (for tests)."""
    plt = pyplot()
    fig = plt.figure(figsize=(6.4, 5.6))
    ax = fig.add_subplot(1, 1, 1, projection="3d")
    draw_object(ax, shape, pos, R, resolution=18)
    draw_hand(ax, hand, q)
    if len(points):
        sc = ax.scatter(*(MM * points).T, c=np.asarray(pressure) * 1e-3, cmap="inferno",
                        s=40, marker="o", edgecolors="k", depthshade=False)
        fig.colorbar(sc, ax=ax, shrink=0.6, pad=0.1, label="pad peak pressure (kPa)")
    verts, _ = surface_mesh(shape, 14)
    frame_axes(ax, np.vstack([pos + verts @ R.T, hand_fk(hand, q[None]).reshape(-1, 3),
                              np.zeros((1, 3))]))
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(0.0, 1.0))
    ax.set_title(f"{title}: closed by wrapping (palm frame)", fontsize=10)
    fig.subplots_adjust(left=0.0, right=0.95, bottom=0.04, top=0.93)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return ax
