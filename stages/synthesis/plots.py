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
    fig.tight_layout()
    fig.savefig(out, dpi=80)
    plt.close(fig)
