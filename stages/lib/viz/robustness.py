"""Figures of perturbed runs: success against each perturbation axis, and a refinement's
search history."""
from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from stages.lib.physics.perturb import AXES

#: axis labels, with the unit each value is shown in and its factor from SI
LABELS = {"mass": ("mass scale", 1.0), "friction": ("friction scale", 1.0),
          "position": ("start offset (mm)", 1e3), "rotation_deg": ("start rotation (deg)", 1.0),
          "tip_radius": ("tip radius change (mm)", 1e3),
          "link_length": ("largest link change (mm)", 1e3),
          "torque_noise": ("torque noise (of limit)", 1.0)}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def success_by_axis(out: Path, runs: Mapping[str, Mapping[str, np.ndarray]], title: str,
                    error_bar: Sequence[float]) -> None:
    """One panel per perturbation axis: every run's largest tracking error over the success
    bar (the larger of position over ``error_bar[0]`` m and orientation over
    ``error_bar[1]`` deg) against the axis's value, a filled marker a success, a cross a
    failure; one colour per named set of runs (before and after a refinement, say)."""
    plt = _plt()
    fig, axes = plt.subplots(2, 4, figsize=(13, 6))
    axes = axes.ravel()
    colours = ["tab:grey", "tab:blue", "tab:green", "tab:orange"]
    for (name, r), colour in zip(runs.items(), colours):
        err = np.maximum(r["position_error_max"] / error_bar[0],
                         r["orientation_error_max_deg"] / error_bar[1])
        err = np.where(np.isfinite(err), err, 10.0)
        ok = r["success"].astype(bool)
        rate = 100.0 * ok.mean()
        for a, ax in zip(range(len(AXES)), axes):
            label, scale = LABELS[AXES[a]]
            x = r["axis_value"][:, a] * scale
            ax.scatter(x[ok], err[ok], s=18, color=colour,
                       label=f"{name}: {rate:.0f} % succeed" if a == 0 else None)
            ax.scatter(x[~ok], err[~ok], s=24, marker="x", color=colour)
            ax.set_xlabel(label)
    for ax in axes[:len(AXES)]:
        ax.axhline(1.0, color="k", lw=0.8, ls="--")
        ax.set_yscale("log")
        ax.set_ylabel("error / bar")
    axes[len(AXES)].axis("off")
    handles, labels = axes[0].get_legend_handles_labels()
    axes[len(AXES)].legend(handles, labels, loc="center", fontsize=9,
                           title="dot: success, cross: failure")
    fig.suptitle(f"{title}: largest tracking error against each perturbation")
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)


def search_history(out: Path, generation: np.ndarray, cost: np.ndarray, nominal: float,
                   title: str) -> None:
    """Every candidate's cost per generation, the best so far, and the nominal settings'."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.scatter(generation + 1, cost, s=14, color="tab:blue", alpha=0.6, label="candidates")
    best = [min(nominal, float(cost[generation <= g].min())) for g in np.unique(generation)]
    ax.plot(np.unique(generation) + 1, best, color="tab:green", marker="o", label="best so far")
    ax.axhline(nominal, color="tab:grey", ls="--", label="nominal settings")
    ax.set_xlabel("generation")
    ax.set_ylabel("cost (failure rate + weighted error)")
    ax.legend(fontsize=8)
    ax.set_title(f"{title}: CMA-ES on the training draws")
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)
