"""The bars each stage's validity checks hold its figures to, as a table the run report shows
(figure against bar beside the stage's own verdict). The numbers are the stages' own
constants and config values, read from where the stages read them, so the page cannot show a
bar the stage did not apply.

Each row: ``check`` (the boolean metric the bar feeds), ``figure`` (a metric), ``op``
(``<=``, ``>=`` or ``==``) and ``bar`` (a number, or the name of a metric holding it)."""
from __future__ import annotations

from typing import Any

from stages.lib.floating_model import bars as B
from stages.lib.hands.bars import KEYFRAME_LIMIT_TOL, KEYFRAME_PENETRATION_TOL


def _rows(check: str, *items: tuple[str, str, Any], info: bool = False
          ) -> list[dict[str, Any]]:
    """Rows of one check; ``info``: the figures are information, not bars the stage holds."""
    return [{"check": check, "figure": f, "op": op, "bar": bar, "info": info}
            for f, op, bar in items]


def bars(config: dict[str, Any]) -> dict[str, list[dict[str, Any]]]:
    """The bar table for the composed ``config`` (a plain dict, as the run's config.yaml)."""
    from stages.lib.physics.loop import (DROP_DEPTH, DROP_TIME, FINAL_POS_TOL, FINAL_ROT_TOL_DEG,
                                 MAX_POS_TOL, MAX_ROT_TOL_DEG)

    synth = ((config.get("stage") or {}).get("synthesis") or {})
    # a contact plan's own checks, floating or whole-hand
    plan = [
        *_rows("valid_balance", ("ne_force_max", "<=", "ne_force_bound"),
               ("ne_torque_max", "<=", "ne_torque_bound")),
        *_rows("valid_contacts", ("surface_distance_max", "<=", B.SURFACE_TOL),
               ("friction_ratio_max", "<=", 1.0 + B.CONE_SLACK),
               ("inactive_force_max", "<=", B.INACTIVE_TOL)),
        *_rows("valid_goal", ("final_position_error", "<=", B.GOAL_POS_TOL),
               ("final_orientation_error_deg", "<=", B.GOAL_ROT_TOL_DEG)),
    ]
    floating = [
        *plan,
        *_rows("valid_path", ("path_position_max", "<=", B.PATH_POS_TOL),
               ("path_rotation_max_deg", "<=", B.PATH_ROT_TOL_DEG),
               ("step_rotation_excess_deg", "<=", 0.0)),
        *_rows("valid_contact_motion", ("contact_speed_max", "<=", B.CONTACT_SPEED_MAX),
               ("contact_reversals", "==", 0)),
        *_rows("valid_table", ("table_slides_kinetic", "==", "table_slides"),
               ("table_power_max", "<=", B.TABLE_POWER_MAX)),
    ]
    synthesis = _rows("valid", ("tracking_max", "<=", synth.get("track_tol")),
                      ("penetration_max", "<=", KEYFRAME_PENETRATION_TOL),
                      ("joint_limit_violation", "<=", KEYFRAME_LIMIT_TOL),
                      ("controllability_max", "<=", synth.get("ratio_tol")))
    whole_hand = [
        *plan,
        *_rows("valid", ("infeasible_frames", "==", 0),
               ("tip_contact_distance_max", "<=", B.TIP_TOL),
               ("penetration_max", "<=", B.PENETRATION_TOL),
               ("joint_limit_violation", "<=", B.LIMIT_TOL),
               ("joint_speed_ratio_max", "<=", 1.0), ("joint_accel_ratio_max", "<=", 1.0),
               ("joint_step_max_deg", "<=", B.JOINT_STEP_MAX_DEG),
               ("tip_angle_excess_deg", "<=", 0.0),
               ("finger_slides_kinetic", "==", "finger_slides"),
               ("torque_ratio_max", "<=", 1.0),
               ("finger_friction_ratio_max", "<=", 1.0 + B.FINGER_CONE_SLACK)),
    ]
    simulate = _rows("success", ("position_error_final", "<=", FINAL_POS_TOL),
                     ("orientation_error_final_deg", "<=", FINAL_ROT_TOL_DEG),
                     ("position_error_max", "<=", MAX_POS_TOL),
                     ("orientation_error_max_deg", "<=", MAX_ROT_TOL_DEG),
                     ("no_contact_longest", "<=", DROP_TIME),
                     ("below_plan_max", "<=", DROP_DEPTH))
    grasp_quality = _rows("force_closure", ("frames_without_force_closure", "==", 0),
                          ("frames_without_admissible_forces", "==", 0))
    lim = ((config.get("stage") or {}).get("contacts") or {})
    tip = lim.get("tip_radius")
    # the automatic choice's limits: chosen contacts hold them; hand-written ones are
    # measured against them, which informs and does not fail the stage
    contacts = _rows("within_limits", ("approach_angle_max_deg", "<=", lim.get("approach_deg")),
                     ("separation_min", ">=", 2.0 * tip if tip is not None else None),
                     ("table_clearance_min", ">=", lim.get("table_clearance")),
                     ("contacts_allowed", "==", "n_contacts"), info=True)
    from stages.lib.hands.fabrication_check import FRAME_TOL, MASS_TOL, OVERLAP_TOL

    fabricate = _rows("matches_model", ("frame_error_max", "<=", FRAME_TOL),
                      ("overlap_outside_joints", "<=", OVERLAP_TOL),
                      ("mass_ratio", ">=", 1.0 - MASS_TOL), ("mass_ratio", "<=", 1.0 + MASS_TOL),
                      ("watertight", "==", True))
    return {"contacts": contacts, "floating": floating, "synthesis": synthesis,
            "whole_hand": whole_hand, "simulate": simulate, "grasp_quality": grasp_quality,
            "fabricate": fabricate}
