"""Figures of the simulated run: the object's planned and simulated pose, per axis."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from stages.lib.geometry import so3


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def tracking(out: Path, t_plan: np.ndarray, p_plan: np.ndarray, q_plan: np.ndarray,
             t_sim: np.ndarray, p_sim: np.ndarray, q_sim: np.ndarray, title: str) -> None:
    """Position (from the planned start, mm) and orientation (the rotation vector from the
    planned start, deg) per axis: plan dashed, simulation solid."""
    plt = _plt()
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    r_plan = np.degrees(so3.log(so3.mul(q_plan, so3.conj(q_plan[:1]))))
    r_sim = np.degrees(so3.log(so3.mul(q_sim, so3.conj(q_plan[:1]))))
    for a, name in enumerate("xyz"):
        line, = ax[0].plot(t_sim, 1e3 * (p_sim[:, a] - p_plan[0, a]), label=f"{name} simulated")
        ax[0].plot(t_plan, 1e3 * (p_plan[:, a] - p_plan[0, a]), ls="--", color=line.get_color(),
                   label=f"{name} planned")
        ax[1].plot(t_sim, r_sim[:, a], color=line.get_color(), label=f"{name} simulated")
        ax[1].plot(t_plan, r_plan[:, a], ls="--", color=line.get_color(), label=f"{name} planned")
    ax[0].set_ylabel("object displacement (mm)")
    ax[1].set_ylabel("rotation from the start (deg)")
    ax[1].set_xlabel("t (s)")
    ax[0].legend(fontsize=6, ncol=3)
    ax[1].legend(fontsize=6, ncol=3)
    fig.suptitle(f"{title}: object pose, planned (dashed) and simulated")
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)


def impedance(out: Path, sim: dict[str, np.ndarray], title: str) -> None:
    """The object impedance controller's own signals against time, as in Wimböck et al.'s
    Figs. 5-12: the object impedance torque m_O and force f_O (virtual frame), the connecting
    springs' tensions, and the virtual frame's rotation and position from its start (rotation
    vector in the start frame's axes; desired dashed)."""
    plt = _plt()
    t = sim["t"]
    fig, ax = plt.subplots(5, 1, figsize=(8, 11), sharex=True)
    q = so3.continuous(sim["controller_frame_quat"])
    rot = so3.log(so3.mul(so3.conj(q[:1]), q))
    rot_des = so3.log(so3.mul(so3.conj(q[:1]), so3.continuous(sim["controller_des_quat"])))
    p0 = sim["controller_frame_pos"][:1]
    for a, name in enumerate("xyz"):
        line, = ax[0].plot(t, sim["controller_m_O"][:, a], label=f"m_O,{name}")
        ax[1].plot(t, sim["controller_f_O"][:, a], color=line.get_color(), label=f"f_O,{name}")
        ax[3].plot(t, rot[:, a], color=line.get_color(), label=f"{name}")
        ax[3].plot(t, rot_des[:, a], ls="--", color=line.get_color(), label=f"{name} desired")
        ax[4].plot(t, 1e3 * (sim["controller_frame_pos"][:, a] - p0[0, a]),
                   color=line.get_color(), label=f"{name}")
        ax[4].plot(t, 1e3 * (sim["controller_des_pos"][:, a] - p0[0, a]), ls="--",
                   color=line.get_color(), label=f"{name} desired")
    for i in range(sim["controller_f_conn"].shape[1]):
        ax[2].plot(t, sim["controller_f_conn"][:, i], label=f"finger {i + 1}")
    labels = ["object impedance torque m_O (N m)", "object impedance force f_O (N)",
              "connecting force f_conn (N)", "virtual frame rotation (rad)",
              "virtual frame position (mm)"]
    for a, lab in zip(ax, labels):
        a.set_ylabel(lab, fontsize=8)
        a.legend(fontsize=6, ncol=4)
        a.grid(alpha=0.3)
    ax[-1].set_xlabel("t (s)")
    fig.suptitle(f"{title}: object impedance controller")
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)
