"""A matplotlib figure of the designed hand with the object and contacts at each keyframe."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from stages.hands.kinematics import finger_fk
from stages.viz.scene import surface_mesh


def keyframe_figure(out: Path, hand: Any, q: np.ndarray, P: Any, shape: Any, title: str,
                    max_panels: int = 8) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    K = len(q)
    idx = np.unique(np.linspace(0, K - 1, min(K, max_panels)).round().astype(int))
    cols = min(4, len(idx))
    rows = int(np.ceil(len(idx) / cols))
    fig = plt.figure(figsize=(3.2 * cols, 3.2 * rows))
    verts, _ = surface_mesh(shape, 14)
    for n, k in enumerate(idx):
        ax = fig.add_subplot(rows, cols, n + 1, projection="3d")
        obj = P.object_p[k] + verts @ P.object_R[k].T
        ax.scatter(*obj.T, s=3, color="0.55", alpha=0.5, depthshade=False)
        for j, (f, s) in enumerate(zip(hand.fingers, hand.q_slices())):
            st = finger_fk(f, q[k:k + 1, s])
            chain = np.vstack([st.o[0], st.tip[0]])
            ax.plot(*chain.T, "-o", ms=2, color=f"C{j}")
            tgt = P.targets[k, j]
            ax.scatter(*tgt, s=12, color=f"C{j}", marker="x" if P.c[k, j] > 0.5 else ".")
        ax.set_title(f"t = {P.times[k]:.2f} s", fontsize=8)
        ax.set_box_aspect((1, 1, 1))
        ax.tick_params(labelsize=5)
    fig.suptitle(f"{title}: designed hand at the keyframes (x: active contact)")
    # fixed margins: tight_layout over 3-D axes costs half a second and gains nothing here
    fig.subplots_adjust(left=0.02, right=0.98, bottom=0.03, top=0.88, wspace=0.15,
                        hspace=0.25)
    fig.savefig(out, dpi=80)
    plt.close(fig)
