"""Grasp quality over the motion: epsilon (L1, L-infinity, exact cone), the optimal forces'
margin, and the peak joint torque against its limit (optimal and planned forces)."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np


def plot_series(ax: Any, t: np.ndarray, y: np.ndarray, label: str, **style: Any) -> Any:
    """A series drawn through its computed frames only: a measure computed on every k-th
    frame is NaN in between, which a plain line would not draw at all; a sparse series gets
    markers so that each sample shows."""
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(y)
    if not ok.all():
        style.setdefault("marker", "o")
        style.setdefault("ms", 3.5)
    line, = ax.plot(np.asarray(t)[ok], y[ok], label=label, **style)
    return line


def quality_over_time(out: Path, t: np.ndarray, q: dict[str, np.ndarray], tau_opt: np.ndarray,
                      tau_plan: np.ndarray, tau_max: np.ndarray | None, title: str) -> Any:
    """Returns the figure's axes (for tests)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = 3 if tau_max is not None else 2
    fig, ax = plt.subplots(rows, 1, figsize=(8, 2.6 * rows), sharex=True)
    plot_series(ax[0], t, q["epsilon_l1"], "epsilon L1 (pyramid)")
    plot_series(ax[0], t, q["epsilon_linf"], "epsilon L-inf (pyramid)")
    plot_series(ax[0], t, q["epsilon_exact"], "epsilon L1 (exact cone)", color="k", ls=":")
    # the wrench space is built from unit normal forces with torques divided by the object's
    # radius, so epsilon is a force per unit of normal force
    ax[0].set_ylabel("epsilon (N per N normal)")
    ax[0].legend(fontsize=7)
    ax[1].plot(t, q["force_margin"], label="optimal forces")
    ax[1].axhline(0.0, color="k", lw=0.5)
    ax[1].set_ylabel("force margin (N)")
    ax[1].legend(fontsize=7)
    if tau_max is not None:
        ax[2].plot(t, (np.abs(tau_opt) / tau_max).max(axis=1, initial=0.0), label="optimal")
        ax[2].plot(t, (np.abs(tau_plan) / tau_max).max(axis=1, initial=0.0), label="planned")
        ax[2].axhline(1.0, color="k", lw=0.5, label="limit")
        ax[2].set_ylabel("peak |tau| / limit (-)")
        ax[2].legend(fontsize=7)
    ax[-1].set_xlabel("t (s)")
    fig.suptitle(f"{title}: grasp quality")
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return ax
