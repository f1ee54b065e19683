"""3-D matplotlib axes for the stages' figures: millimetres, equal scales, few ticks."""
from __future__ import annotations

from typing import Any

import numpy as np

#: drawn in mm: hands and paths are tens of millimetres across, and metre ticks read 0.02,
#: 0.04, ...
MM = 1e3


def pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def frame_axes(ax: Any, points_m: np.ndarray, fontsize: float = 7) -> None:
    """Equal scales on x, y and z (a cube around the points), axes labelled in mm, few
    ticks so that they do not overlap."""
    from matplotlib.ticker import MaxNLocator

    pts = MM * np.asarray(points_m, dtype=float).reshape(-1, 3)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre, half = (lo + hi) / 2, max(float((hi - lo).max()) / 2, 5.0) * 1.05
    for set_lim, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre):
        set_lim(c - half, c + half)
    ax.set_box_aspect((1, 1, 1))
    for axis, name in ((ax.xaxis, "x"), (ax.yaxis, "y"), (ax.zaxis, "z")):
        axis.set_major_locator(MaxNLocator(4))
        getattr(ax, f"set_{name}label")(f"{name} (mm)", fontsize=fontsize, labelpad=-2)
    ax.tick_params(labelsize=fontsize - 1.5, pad=0)
