"""The figure of a grasp's initial contacts: the object's surface samples at the start pose
(those a contact may take, and those it may not), the contacts with their inward normals, and
the direction from the object towards the palm."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from stages.lib.viz.axes3d import MM, frame_axes, pyplot


def contacts_figure(out: Path, samples_w: np.ndarray, allowed: np.ndarray,
                    contacts_w: np.ndarray, normals_w: np.ndarray, centre: np.ndarray,
                    towards_palm: np.ndarray, title: str) -> None:
    """Two views of the same scene (world, mm); normals drawn inward, a third of the
    object's size long."""
    plt = pyplot()
    fig = plt.figure(figsize=(10, 5))
    size = float(np.ptp(samples_w, axis=0).max()) if len(samples_w) else 0.05
    arrow = MM * size / 3
    for k, (elev, azim) in enumerate(((25, -60), (25, 30))):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        s = MM * samples_w
        ax.scatter(*s[allowed].T, s=3, c="tab:green", alpha=0.35, label="allowed")
        ax.scatter(*s[~allowed].T, s=3, c="lightgrey", alpha=0.35, label="not allowed")
        c = MM * contacts_w
        ax.scatter(*c.T, s=60, c="tab:red", depthshade=False, label="contacts")
        ax.quiver(*c.T, *(-normals_w * arrow).T, color="tab:red")
        for i, p in enumerate(c):
            ax.text(*p, f" {i}", fontsize=8)
        o = MM * centre
        ax.quiver(*o, *(towards_palm * 1.5 * arrow), color="tab:blue", label="to the palm")
        frame_axes(ax, np.vstack([samples_w, contacts_w, centre + towards_palm * size]))
        ax.view_init(elev=elev, azim=azim)
        if k == 0:
            ax.legend(fontsize=7, loc="upper left")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
