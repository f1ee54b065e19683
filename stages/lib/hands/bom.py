"""A hand's bill of materials: the printed parts, the joint hardware, and per drive (hand
coordinate) the peak torque and speed that the plan and the simulations ask of it, with the
servo that covers them at a stated safety factor."""
from __future__ import annotations

import csv
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from stages.lib.hands.morphology import Hand


def plan_peaks(t: np.ndarray, q: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per coordinate (nq,): the plan's largest |torque| (N m) and |speed| (rad/s), its speeds
    those of the frames' finite differences (the plan is linear in between)."""
    speed = np.abs(np.diff(q, axis=0) / np.diff(t)[:, None]).max(axis=0) if len(t) > 1 \
        else np.zeros(q.shape[1])
    return np.abs(tau).max(axis=0), speed


def drives(hand: Hand, plan: tuple[np.ndarray, np.ndarray],
           simulated: Sequence[tuple[Any, Any]], safety: float,
           servos: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One row per hand coordinate: the joints it drives, the plan's and the simulations'
    (nominal and perturbed, each (torque (nq,), speed (nq,))) peaks, the need (``safety``
    times the largest) and the lightest servo whose stall torque and free speed cover it
    (none: the row says so)."""
    names = [[f"{f.name}_j{i}" for i in range(f.joints) if int(f.source[i]) == k]
             for f in hand.fingers for k in range(f.dof)]
    tau_sim = np.max([np.asarray(s[0], float) for s in simulated], axis=0) if simulated \
        else np.zeros(hand.nq)
    qd_sim = np.max([np.asarray(s[1], float) for s in simulated], axis=0) if simulated \
        else np.zeros(hand.nq)
    by_mass = sorted(servos, key=lambda s: (float(s["mass"]), float(s["torque"])))
    rows = []
    for k in range(hand.nq):
        need_tau = safety * max(float(plan[0][k]), float(tau_sim[k]))
        need_qd = safety * max(float(plan[1][k]), float(qd_sim[k]))
        pick = next((s for s in by_mass if float(s["torque"]) >= need_tau
                     and float(s["speed"]) >= need_qd), None)
        rows.append({"drive": k, "joints": " ".join(names[k]),
                     "torque_limit": float(hand.tau_max[k]),
                     "plan_torque_peak": float(plan[0][k]), "sim_torque_peak": float(tau_sim[k]),
                     "plan_speed_peak": float(plan[1][k]), "sim_speed_peak": float(qd_sim[k]),
                     "torque_needed": need_tau, "speed_needed": need_qd,
                     "servo": pick["name"] if pick else "",
                     "servo_mass": float(pick["mass"]) if pick else float("nan")})
    return rows


def write_bom(path: Path, parts: Sequence[Mapping[str, Any]],
              hardware: Sequence[Mapping[str, Any]], drive_rows: Sequence[Mapping[str, Any]],
              safety: float) -> None:
    """bom.csv: a section per kind (part, hardware, drive) under one header."""
    cols = ["kind", "item", "quantity", "file", "volume_cm3", "mass_g", "joints",
            "plan_torque_peak_Nm", "sim_torque_peak_Nm", "plan_speed_peak_rad_s",
            "sim_speed_peak_rad_s", f"torque_needed_Nm_x{safety:g}",
            f"speed_needed_rad_s_x{safety:g}", "torque_limit_Nm"]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for p in parts:
            w.writerow(["part", p["name"], 1, p["file"], f"{p['volume'] * 1e6:.3f}",
                        f"{p['mass'] * 1e3:.2f}"] + [""] * (len(cols) - 6))
        for h in hardware:
            w.writerow(["hardware", h["name"], h["quantity"], "", "",
                        f"{h['mass'] * 1e3:.2f}"] + [""] * (len(cols) - 6))
        for d in drive_rows:
            w.writerow(["drive", d["servo"] or "no listed servo covers it", 1, "", "",
                        "" if not d["servo"] else f"{d['servo_mass'] * 1e3:.1f}", d["joints"],
                        f"{d['plan_torque_peak']:.4f}", f"{d['sim_torque_peak']:.4f}",
                        f"{d['plan_speed_peak']:.3f}", f"{d['sim_speed_peak']:.3f}",
                        f"{d['torque_needed']:.4f}", f"{d['speed_needed']:.3f}",
                        f"{d['torque_limit']:.4f}"])
