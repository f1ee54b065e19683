"""Figures of the whole-hand plan: joint trajectories, contact forces, slip."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def joint_trajectories(out: Path, t: np.ndarray, q: np.ndarray, q_min: np.ndarray,
                       q_max: np.ndarray, tau: np.ndarray, tau_max: np.ndarray,
                       title: str) -> None:
    plt = _plt()
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for a in range(q.shape[1]):
        line, = ax[0].plot(t, np.degrees(q[:, a]), label=f"q{a}")
        ax[0].axhline(np.degrees(q_max[a]), color=line.get_color(), lw=0.5, ls=":")
        ax[0].axhline(np.degrees(q_min[a]), color=line.get_color(), lw=0.5, ls=":")
        ax[1].plot(t, tau[:, a] / tau_max[a], color=line.get_color())
    ax[0].set_ylabel("joint angle (deg)")
    ax[1].set_ylabel("torque / limit (-)")
    ax[1].axhline(1.0, color="k", lw=0.5)
    ax[1].axhline(-1.0, color="k", lw=0.5)
    ax[1].set_xlabel("t (s)")
    ax[0].legend(fontsize=6, ncol=6)
    fig.suptitle(f"{title}: joint trajectories (dotted: limits) and torques")
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)


def forces_and_slip(out: Path, t: np.ndarray, f: np.ndarray, c: np.ndarray,
                    rolling: np.ndarray, sliding: np.ndarray, title: str) -> None:
    """Contact force magnitudes, and per hand contact the cumulative rolling (the contact's
    path over the object) and true sliding (of the two material points at the contact)."""
    plt = _plt()
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for j in range(f.shape[1]):
        line, = ax[0].plot(t, np.linalg.norm(f[:, j] * c[:, j, None], axis=1),
                           label=f"contact {j}")
        if j < rolling.shape[1]:
            ax[1].plot(t, 1e3 * rolling[:, j], color=line.get_color())
            ax[1].plot(t, 1e3 * sliding[:, j], color=line.get_color(), ls="--")
    ax[0].set_ylabel("|c f| (N)")
    ax[0].legend(fontsize=7)
    ax[1].set_ylabel("cumulative distance (mm)")
    ax[1].set_xlabel("t (s)")
    fig.suptitle(f"{title}: contact forces; rolling (solid) and true sliding (dashed)")
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)


def rolling_check(out: Path, t: np.ndarray, q: np.ndarray, q_rolled: np.ndarray, hand,
                  title: str) -> None:
    """Per finger, the optimised joint trajectories (solid) and those of pure rolling
    integrated from each contact span's first frame (dashed; Härtl's rolling kinematics)."""
    plt = _plt()
    n = len(hand.fingers)
    fig, ax = plt.subplots(n, 1, figsize=(8, 2.2 * n + 0.6), sharex=True, squeeze=False)
    for i, (f, sl) in enumerate(zip(hand.fingers, hand.q_slices())):
        a = ax[i, 0]
        for k in range(sl.start, sl.stop):
            line, = a.plot(t, np.degrees(q[:, k]), label=f"q{k - sl.start} optimised")
            a.plot(t, np.degrees(q_rolled[:, k]), color=line.get_color(), ls="--",
                   label=f"q{k - sl.start} rolled")
        a.set_ylabel(f"{f.name} (deg)")
        a.legend(fontsize=6, ncol=4)
    ax[-1, 0].set_xlabel("t (s)")
    fig.suptitle(f"{title}: joints, optimised (solid) and pure rolling (dashed)")
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)
