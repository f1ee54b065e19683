"""The goal path's figure: the object centre's path in 3-D, and distance and rotation from
the start against time."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from stages.lib.geometry import so3
from stages.lib.viz.axes3d import MM, frame_axes, pyplot


def goal_path(out: Path, path: Any, title: str) -> list[Any]:
    """Returns the figure's axes (for tests)."""
    plt = pyplot()
    fig = plt.figure(figsize=(10, 4.2))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax.plot(*(MM * path.pos).T, "-", color="tab:blue", label="object centre")
    g = path.goal_mask
    ax.scatter(*(MM * path.pos[g]).T, s=8, color="tab:red", depthshade=False, label="goals")
    shown = [path.pos]
    if path.ce_mask.any():
        ax.plot(*(MM * path.ce_target[path.ce_mask]).T, "-", color="tab:green",
                label="ce target")
        shown.append(path.ce_target[path.ce_mask])
    # a cube around the path: a straight path along x would otherwise squash y and z to a
    # sliver and stack their tick labels
    frame_axes(ax, np.vstack(shown), fontsize=8)
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title("path (world frame)", fontsize=9)
    ax2 = fig.add_subplot(1, 2, 2)
    d, = ax2.plot(path.t, MM * np.linalg.norm(path.pos - path.pos[0], axis=1),
                  color="tab:orange", label="distance from start")
    ax2.set_xlabel("t (s)")
    ax2.set_ylabel("distance from start (mm)")
    ax3 = ax2.twinx()
    r, = ax3.plot(path.t, np.degrees(so3.quatdist(path.quat[0], path.quat)), color="tab:blue",
                  ls="--", label="rotation from start")
    ax3.set_ylabel("rotation from start (deg)")
    ax2.legend(handles=[d, r], fontsize=7, loc="upper left")
    fig.suptitle(f"{title}: goal path")
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return [ax, ax2, ax3]
