"""The validity checks of a floating plan (DESIGN 6.1), as numbers and one boolean."""
from __future__ import annotations

from typing import Any

import numpy as np

from stages.lib.floating_model.bars import (BALANCE_REL, CONE_SLACK, GOAL_POS_TOL, GOAL_ROT_TOL_DEG,
                                 INACTIVE_TOL, SURFACE_TOL)
from stages.lib.floating_model.problem import FloatingModel, FloatingState, required_wrench
from stages.lib.geometry import so3


def exact_force_bound(model: FloatingModel) -> float:
    g = float(np.linalg.norm(model.gravity))
    return BALANCE_REL * (model.mass * g if g > 0 else model.force_scale)


def exact_torque_bound(model: FloatingModel) -> float:
    return exact_force_bound(model) * model.shape.bounding_radius()


def force_bound(model: FloatingModel) -> float:
    """1 % of the weight, or 1 mN without gravity."""
    g = float(np.linalg.norm(model.gravity))
    return 0.01 * model.mass * g if g > 0 else 1e-3


def torque_bound(model: FloatingModel) -> float:
    """The force bound at the object's largest radius."""
    return force_bound(model) * model.shape.bounding_radius()


def check(model: FloatingModel, x: np.ndarray, final_pos: np.ndarray, final_quat: np.ndarray,
          exact: bool = False) -> dict[str, Any]:
    """The checks of DESIGN 6.1; ``exact`` holds the balance to DESIGN 11's exact bounds
    rather than the optimiser's convergence figures (1 % of the weight)."""
    s = FloatingState(model, x)
    active = s.c > 0.5
    applied = s.c[..., None] * s.f
    force_req, torque_req = required_wrench(model, s)
    ne_force = np.linalg.norm(applied.sum(axis=1) - force_req, axis=1)
    ne_torque = np.linalg.norm(so3.cross(s.Rr, applied).sum(axis=1) - torque_req, axis=1)
    axis = np.where(model.is_env[None, :, None], np.array([0.0, 0.0, 1.0]),
                    -np.einsum("tab,tjb->tja", s.Rm, s.n_b))
    fn = np.einsum("tja,tja->tj", s.f, axis)
    ft = np.linalg.norm(s.f - fn[..., None] * axis, axis=-1)
    mu = model.mu[None, :]
    ratio = np.where(fn > 1e-12, ft / np.maximum(mu * fn, 1e-300),
                     np.where(ft > 1e-9, np.inf, 0.0))
    surf = np.abs(s.sd)
    # a table contact must also be on the table
    table_gap = np.abs(s.w[..., 2] - model.table_height)
    surf_all = np.where(model.is_env[None, :], np.maximum(surf, table_gap), surf)
    inactive_force = np.linalg.norm(applied, axis=-1)[~active]
    pos_err = float(np.linalg.norm(s.p[-1] - final_pos))
    rot_err = float(np.degrees(so3.quatdist(s.q[-1], final_quat)))
    out = {
        "ne_force_max": float(ne_force.max()),
        "ne_torque_max": float(ne_torque.max()),
        "ne_force_bound": exact_force_bound(model) if exact else force_bound(model),
        "ne_torque_bound": exact_torque_bound(model) if exact else torque_bound(model),
        "surface_distance_max": float(surf_all[active].max(initial=0.0)),
        "friction_ratio_max": float(ratio[active].max(initial=0.0)),
        "normal_force_min": float(fn[active].min(initial=0.0)),
        "inactive_force_max": float(inactive_force.max(initial=0.0)),
        "final_position_error": pos_err,
        "final_orientation_error_deg": rot_err,
        "active_fraction": float(active.mean()),
    }
    out["valid_balance"] = bool(out["ne_force_max"] <= out["ne_force_bound"]
                                and out["ne_torque_max"] <= out["ne_torque_bound"])
    out["valid_contacts"] = bool(out["surface_distance_max"] <= SURFACE_TOL
                                 and out["friction_ratio_max"] <= 1.0 + CONE_SLACK
                                 and out["normal_force_min"] >= -1e-9
                                 and out["inactive_force_max"] <= INACTIVE_TOL)
    out["valid_goal"] = bool(pos_err <= GOAL_POS_TOL and rot_err <= GOAL_ROT_TOL_DEG)
    out["valid"] = out["valid_balance"] and out["valid_contacts"] and out["valid_goal"]
    return out
