"""PNG figures of a floating plan: object path, contact forces, the c schedule."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from stages.lib.geometry import so3


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def object_path(out: Path, t, pos, quat, goal_t, goal_pos, goal_quat, title: str) -> None:
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.6))
    for i, name in enumerate("xyz"):
        ax[0].plot(t, 1e3 * pos[:, i], label=f"{name} plan")
        ax[0].plot(goal_t, 1e3 * goal_pos[:, i], "o", ms=3, color=f"C{i}", alpha=0.6)
    ax[0].set_xlabel("t (s)")
    ax[0].set_ylabel("position (mm)")
    ax[0].legend(fontsize=7)
    ax[1].plot(t, np.degrees(so3.quatdist(quat[0], quat)), label="plan")
    ax[1].plot(goal_t, np.degrees(so3.quatdist(quat[0], goal_quat)), "o", ms=3, label="goals")
    ax[1].set_xlabel("t (s)")
    ax[1].set_ylabel("rotation from start (deg)")
    ax[1].legend(fontsize=7)
    fig.suptitle(f"{title}: object path (dots: goals)")
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)


def contact_forces(out: Path, t, force, c, labels, title: str) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 3.6))
    mag = np.linalg.norm(force * c[..., None], axis=-1)
    for j, lab in enumerate(labels):
        ax.plot(t, mag[:, j], label=lab)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("|c f| (N)")
    ax.legend(fontsize=7)
    ax.set_title(f"{title}: contact forces")
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)


def contact_schedule(out: Path, t, c, labels, title: str) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 0.6 + 0.35 * len(labels)))
    im = ax.imshow(c.T, aspect="auto", cmap="viridis", vmin=0, vmax=1, interpolation="nearest",
                   extent=(t[0], t[-1], len(labels) - 0.5, -0.5))
    ax.set_yticks(range(len(labels)), labels, fontsize=7)
    ax.set_xlabel("t (s)")
    fig.colorbar(im, ax=ax, label="c")
    ax.set_title(f"{title}: contact invariants c", fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)
