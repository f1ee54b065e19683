"""Grasp quality over the motion: epsilon (L1, L-infinity, exact cone), the optimal forces'
margin, and the peak joint torque against its limit (optimal and planned forces)."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def quality_over_time(out: Path, t: np.ndarray, q: dict[str, np.ndarray], tau_opt: np.ndarray,
                      tau_plan: np.ndarray, tau_max: np.ndarray | None, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = 3 if tau_max is not None else 2
    fig, ax = plt.subplots(rows, 1, figsize=(8, 2.6 * rows), sharex=True)
    ax[0].plot(t, q["epsilon_l1"], label="epsilon L1 (pyramid)")
    ax[0].plot(t, q["epsilon_linf"], label="epsilon L-inf (pyramid)")
    ex = q["epsilon_exact"] > 0
    ax[0].plot(t[ex], q["epsilon_exact"][ex], "k.", ms=3, label="epsilon L1 (exact cone)")
    ax[0].set_ylabel("epsilon")
    ax[0].legend(fontsize=7)
    ax[1].plot(t, q["force_margin"])
    ax[1].axhline(0.0, color="k", lw=0.5)
    ax[1].set_ylabel("force margin (N)")
    if tau_max is not None:
        ax[2].plot(t, (np.abs(tau_opt) / tau_max).max(axis=1, initial=0.0), label="optimal")
        ax[2].plot(t, (np.abs(tau_plan) / tau_max).max(axis=1, initial=0.0), label="planned")
        ax[2].axhline(1.0, color="k", lw=0.5)
        ax[2].set_ylabel("peak |tau| / limit")
        ax[2].legend(fontsize=7)
    ax[-1].set_xlabel("t (s)")
    fig.suptitle(f"{title}: grasp quality")
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)
