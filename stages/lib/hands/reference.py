"""Reference hands from ``conf/hand/*.yaml``: explicit fingers, or (the human hand of 003)
Denavit-Hartenberg chains scaled by hand length and breadth."""
from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from stages.lib.geometry import so3
from stages.lib.hands.mirror import SIDE_NORMAL, mirror_hand
from stages.lib.hands.morphology import A_MAX, V_MAX, Finger, Hand


def dh_finger(name: str, rows: np.ndarray, q_min: np.ndarray, q_max: np.ndarray,
              base_pos: np.ndarray, base_quat: np.ndarray, tau_max: float,
              link_radius: float, tip_radius: float, v_max: float = V_MAX,
              a_max: float = A_MAX, tip_surface: str = "hemisphere") -> Finger:
    """A standard D-H chain (rows: theta offset, d, a, alpha; T_i = Rz(theta) Tz(d) Tx(a)
    Rx(alpha)) in this project's convention: joint i turns about Rx(A_{i-1}) z in the
    un-twisted frame of link i-1, where A_{i-1} is the sum of the previous alphas, and link i
    extends a_i along x. A theta offset on the first joint turns the base frame."""
    rows = np.asarray(rows, dtype=float)
    if np.any(rows[:, 1] != 0):
        raise ValueError(f"{name}: D-H offsets d are not supported")
    if np.any(rows[1:, 0] != 0):
        raise ValueError(f"{name}: theta offsets are supported on the first joint only")
    twist = np.concatenate([[0.0], np.cumsum(rows[:-1, 3])])
    axes = np.stack([[0.0, -np.sin(a), np.cos(a)] for a in twist])
    quat = so3.mul(base_quat, so3.from_axis_angle(np.array([0, 0, 1.0]), rows[0, 0]))
    return Finger(name=name, base_pos=base_pos, base_quat=quat, axes=axes, lengths=rows[:, 2],
                  q_min=q_min, q_max=q_max, tau_max=tau_max, link_radius=link_radius,
                  tip_radius=tip_radius, v_max=v_max, a_max=a_max, tip_surface=tip_surface)


def human_hand(cfg: Mapping[str, Any]) -> Hand:
    HL, HB = float(cfg["hand_length"]), float(cfg["hand_breadth"])
    fingers = []
    for name, d in cfg["digits"].items():
        seg = np.asarray(d["segments"], dtype=float) * HL  # fractions of HL
        # 003's D-H table: theta = q + offsets, d = 0, a = (0, l1, 0, l2, l3), alpha
        a = [0.0, seg[0], 0.0, seg[1], seg[2] + (seg[3] if len(seg) > 3 else 0.0)]
        rows = np.stack([np.radians(cfg["dh"]["theta_offset_deg"]), np.zeros(5), a,
                         np.radians(cfg["dh"]["alpha_deg"])], axis=1)
        base = np.array([d["base"][0] * HB, d["base"][1] * HL, 0.0])
        turn = so3.from_rpy(np.radians(np.asarray(d.get("base_rpy_deg") or [0.0] * 3, float)))
        fingers.append(dh_finger(
            name, rows, np.radians(cfg["dh"]["q_min_deg"]), np.radians(cfg["dh"]["q_max_deg"]),
            base, turn, float(cfg.get("tau_max", 2.0)),
            float(cfg.get("link_radius", 0.008)), float(cfg.get("tip_radius", 0.008)),
            float(cfg.get("v_max", V_MAX)), float(cfg.get("a_max", A_MAX)),
            str(cfg.get("tip_surface") or "hemisphere")))
    hand = Hand(name=str(cfg.get("name", "human")), fingers=fingers,
                density=float(cfg.get("density", 1100.0)),
                palm_radius=float(cfg.get("palm_radius", 0.5 * HB)),
                notes=str(cfg.get("notes", "")))
    if cfg.get("side", "right") == "left":
        # the digits spread across the breadth, along the palm's x axis: the left hand is
        # the right's reflection through the palm's yz plane
        return mirror_hand(hand, SIDE_NORMAL, f"{hand.name}_left")
    return hand


def load(cfg: Mapping[str, Any]) -> Hand:
    """A hand from its config node."""
    if cfg.get("builder") == "dh":
        return human_hand(cfg)
    return Hand.from_dict(cfg)
