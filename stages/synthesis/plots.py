"""A matplotlib figure of the designed hand with the object and contacts at each keyframe."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from stages.lib.hands.kinematics import hand_fk
from stages.lib.viz.hand_plot import MM, draw_hand, draw_object, frame_axes, pyplot
from stages.lib.geometry.mesh import surface_mesh


def keyframe_figure(out: Path, hand: Any, q: np.ndarray, P: Any, shape: Any, title: str,
                    max_panels: int = 8) -> Any:
    """Up to ``max_panels`` keyframes, palm frame, mm; one legend for the fingers and the
    contact markers. Returns the figure's axes (for tests)."""
    from matplotlib.lines import Line2D

    plt = pyplot()
    K = len(q)
    idx = np.unique(np.linspace(0, K - 1, min(K, max_panels)).round().astype(int))
    cols = min(4, len(idx))
    rows = int(np.ceil(len(idx) / cols))
    fig = plt.figure(figsize=(3.3 * cols, 3.3 * rows + 0.5))
    verts, _ = surface_mesh(shape, 14)
    # one frame for every panel, so that the object's motion shows between them
    extent = np.vstack([P.object_p[k] + verts @ P.object_R[k].T for k in idx]
                       + [hand_fk(hand, q[idx]).reshape(-1, 3), np.zeros((1, 3))])
    axes = []
    for n, k in enumerate(idx):
        ax = fig.add_subplot(rows, cols, n + 1, projection="3d")
        draw_object(ax, shape, P.object_p[k], P.object_R[k])
        draw_hand(ax, hand, q[k])
        for j in range(len(hand.fingers)):
            active = P.c[k, j] > 0.5
            ax.scatter(*(MM * P.targets[k, j]), s=22 if active else 10, color=f"C{j}",
                       marker="x" if active else "o", depthshade=False)
        ax.set_title(f"t = {P.times[k]:.2f} s", fontsize=8)
        frame_axes(ax, extent, fontsize=6)
        axes.append(ax)
    handles = [Line2D([], [], color=f"C{j}", marker="o", ms=3, label=f.name)
               for j, f in enumerate(hand.fingers)]
    handles += [Line2D([], [], ls="", marker="x", color="k",
                       label="active contact point (c > 0.5)"),
                Line2D([], [], ls="", marker="o", ms=3, color="k",
                       label="inactive contact point"),
                Line2D([], [], ls="", marker="s", ms=4, color="k", label="fingertip centre"),
                Line2D([], [], ls="", marker=".", color="0.6", label="object surface")]
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 5), fontsize=7,
               frameon=False)
    fig.suptitle(f"{title}: designed hand at the keyframes (palm frame)")
    # fixed margins: tight_layout over 3-D axes costs half a second and gains nothing here
    height = fig.get_figheight()  # the legend takes its 0.8 inch at the bottom
    fig.subplots_adjust(left=0.02, right=0.98, bottom=0.8 / height, top=1 - 0.75 / height,
                        wspace=0.15, hspace=0.25)
    fig.savefig(out, dpi=80)
    plt.close(fig)
    return axes
