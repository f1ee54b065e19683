"""Whether a floating plan is a motion a physics engine would accept (DESIGN 11), beyond
balance and cones at each frame: what happens between frames.

- **Commanded path.** At every goal frame the pose is the commanded one (within
  ``PATH_POS_TOL``, ``PATH_ROT_TOL_DEG``), and no step rotates by more than twice the
  commanded step plus ``STEP_ROT_SLACK_DEG``.
- **Hand contacts move as a fingertip could.** An active hand contact (c = 1 at both ends of
  a step) moves over the object (object frame) at most ``CONTACT_SPEED_MAX``, and its path on
  the object does not go back and forth: a reversal (two consecutive displacements pointing
  against each other) larger than ``REVERSAL_MAX`` (the shorter of the two) fails.
- **The table only resists.** A table contact *slides* in a step when the object's material
  point at it (the point r_t of the object, from frame t-1 to t) moves more than
  ``SLIDE_STEP`` along the table; its friction must then be kinetic: at least
  ``KINETIC_RATIO_MIN`` of mu f_n and within ``KINETIC_ANGLE_MAX_DEG`` of opposing the slide.
  On every step the table's friction power on the object, f_t . v, is at most
  ``TABLE_POWER_MAX`` (a passive table never does positive work).

Sticking against rolling of hand contacts is decided with the fingertip, by the whole-hand
stage. Every figure comes with the frame where it is worst.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from stages.lib.floating_model.bars import (CONTACT_SPEED_MAX, KINETIC_ANGLE_MAX_DEG, KINETIC_RATIO_MIN,
                                 PATH_POS_TOL, PATH_ROT_TOL_DEG, REVERSAL_MAX, SLIDE_STEP,
                                 STEP_ROT_SLACK_DEG, TABLE_POWER_MAX)
from stages.lib.floating_model.problem import EZ, FloatingModel, FloatingState, table_slip_velocity
from stages.lib.geometry import so3


def _worst(values: np.ndarray, frames: np.ndarray) -> tuple[float, int]:
    if values.size == 0:
        return 0.0, -1
    k = int(np.argmax(values))
    return float(values[k]), int(frames[k])


def executability(model: FloatingModel, x: np.ndarray, goal_pos: np.ndarray,
                  goal_quat: np.ndarray, goal_mask: np.ndarray) -> dict[str, Any]:
    """The figures and verdicts of the module docstring; ``goal_*`` are the motion stage's
    per-frame commanded poses and which frames are goals."""
    s = FloatingState(model, x)
    T = model.T
    dt = model.dt
    out: dict[str, Any] = {}
    frames = np.arange(T)
    g = np.asarray(goal_mask, dtype=bool)
    dev_p = np.linalg.norm(s.p - goal_pos, axis=1)[g]
    dev_r = np.degrees(so3.quatdist(s.q, goal_quat))[g]
    out["path_position_max"], out["path_position_frame"] = _worst(dev_p, frames[g])
    out["path_rotation_max_deg"], out["path_rotation_frame"] = _worst(dev_r, frames[g])
    step = np.degrees(so3.quatdist(s.q[1:], s.q[:-1]))
    commanded = np.degrees(so3.quatdist(goal_quat[1:], goal_quat[:-1]))
    out["step_rotation_max_deg"] = float(step.max(initial=0.0))
    out["step_rotation_excess_deg"], out["step_rotation_frame"] = _worst(
        step - 2 * commanded - STEP_ROT_SLACK_DEG, frames[1:])
    active = s.c > 0.5
    both = active[1:] & active[:-1]
    hand = both & ~model.is_env[None, :]
    d = s.r[1:] - s.r[:-1]
    speed = np.linalg.norm(d, axis=-1) / dt
    tt = np.broadcast_to(frames[1:, None], speed.shape)
    out["contact_speed_max"], out["contact_speed_frame"] = _worst(speed[hand], tt[hand])
    out["contact_path_on_object"] = float((speed * dt)[hand].sum())
    rev, rev_t = np.zeros(0), np.zeros(0, dtype=np.int64)
    if T > 2:
        dots = np.einsum("tja,tja->tj", d[1:], d[:-1])
        size = np.minimum(np.linalg.norm(d[1:], axis=-1), np.linalg.norm(d[:-1], axis=-1))
        keep = hand[1:] & hand[:-1] & (dots < 0)
        rev, rev_t = size[keep], np.broadcast_to(frames[1:-1, None], size.shape)[keep]
    out["contact_reversal_max"], out["contact_reversal_frame"] = _worst(rev, rev_t)
    out["contact_reversals"] = int((rev > REVERSAL_MAX).sum())
    out.update(table_slides=0, table_slides_kinetic=0, table_power_max=0.0,
               table_power_frame=-1, table_slide_distance=0.0, table_not_kinetic_frame=-1)
    if model.n_env and T > 1:
        v = table_slip_velocity(model, s)
        fa = s.c[1:, :, None] * s.f[1:]
        fn = np.einsum("tja,a->tj", fa, EZ)
        ft = fa - fn[..., None] * EZ
        on = both & model.is_env[None, :]
        vn, ftn = np.linalg.norm(v, axis=-1), np.linalg.norm(ft, axis=-1)
        slides = on & (vn * dt > SLIDE_STEP)
        cosang = -np.einsum("tja,tja->tj", ft, v) / np.maximum(ftn * vn, 1e-300)
        kinetic = (ftn >= KINETIC_RATIO_MIN * model.mu[None, :] * fn) & (
            cosang >= np.cos(np.radians(KINETIC_ANGLE_MAX_DEG)))
        power = np.einsum("tja,tja->tj", ft, v)
        out["table_slides"] = int(slides.sum())
        out["table_slides_kinetic"] = int((slides & kinetic).sum())
        out["table_slide_distance"] = float((vn * dt)[slides].sum())
        bad = slides & ~kinetic
        if bad.any():
            out["table_not_kinetic_frame"] = int(np.argwhere(bad)[0, 0]) + 1
        out["table_power_max"], out["table_power_frame"] = _worst(power[on], tt[on])
    out["valid_path"] = bool(out["path_position_max"] <= PATH_POS_TOL
                             and out["path_rotation_max_deg"] <= PATH_ROT_TOL_DEG
                             and out["step_rotation_excess_deg"] <= 0.0)
    out["valid_contact_motion"] = bool(out["contact_speed_max"] <= CONTACT_SPEED_MAX
                                       and out["contact_reversals"] == 0)
    out["valid_table"] = bool(out["table_slides_kinetic"] == out["table_slides"]
                              and out["table_power_max"] <= TABLE_POWER_MAX)
    return out


def failures(e: dict[str, Any]) -> list[str]:
    """The failed checks, each with its figure and frame, for a stage's reason line."""
    out = []
    if not e["valid_path"]:
        out.append(f"path {1e3 * e['path_position_max']:.2f} mm / "
                   f"{e['path_rotation_max_deg']:.2f} deg (frame "
                   f"{e['path_position_frame']}), step rotation excess "
                   f"{e['step_rotation_excess_deg']:.2f} deg (frame {e['step_rotation_frame']})")
    if not e["valid_contact_motion"]:
        out.append(f"contact speed {1e3 * e['contact_speed_max']:.1f} mm/s (frame "
                   f"{e['contact_speed_frame']}), {e['contact_reversals']} reversals")
    if not e["valid_table"]:
        out.append(f"table: {e['table_slides'] - e['table_slides_kinetic']} of "
                   f"{e['table_slides']} slides not kinetic (frame "
                   f"{e['table_not_kinetic_frame']}), friction power "
                   f"{e['table_power_max']:.2e} W (frame {e['table_power_frame']})")
    return out
