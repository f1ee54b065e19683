"""A whole-hand plan for a given hand: the model, the solve from a start, the exact forces of
every frame and the plan's checks. The ``whole_hand`` stage plans from the hand provider's
keyframes; the mechanism refinement re-fits a plan it already has to a changed hand, warm
from that plan (:func:`refit`)."""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any, Callable, Mapping

import numpy as np

from stages.lib.floating_model.build import build_model
from stages.lib.floating_model.postprocess import PostResult, postprocess
from stages.lib.floating_model.problem import FloatingModel
from stages.lib.floating_model.validity import check, force_bound, torque_bound
from stages.lib.geometry import so3
from stages.lib.hands.morphology import Hand
from stages.lib.optimisation.solver import SolveResult
from stages.lib.tasks.model import ObjectModel
from stages.lib.whole_hand_model.checks import (contact_modes, grip, joint_rates,
                                                rolling_check, sliding_steps,
                                                subframe_penetration, verdict)
from stages.lib.whole_hand_model.problem import WholeHandModel, WholeHandState
from stages.lib.whole_hand_model.solve import (fixed_bodies, hand_checks, initial_q,
                                               plan_vector, solve, tip_axes, torque_map)

#: the share of each drive's torque limit that the grip to spare may take: the rest is the
#: controller's, to correct what the bench does otherwise than the plan
TORQUE_SHARE = 0.5

Progress = Callable[..., None]


@dataclass
class Plan:
    """A solved whole-hand plan and its checks."""

    model: WholeHandModel
    res: SolveResult
    post: PostResult
    x: np.ndarray
    state: WholeHandState
    figures: dict[str, Any]
    series: dict[str, Any]
    ok: bool
    why: str
    #: what the plan kept took after its first solve fell short
    used: list[str] = field(default_factory=list)
    start: str = "frontal"

    @property
    def floating(self) -> FloatingModel:
        return self.model.floating

    def arrays(self, goals: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The whole-hand artifact's arrays (the plan's contract with simulate and after)."""
        fs, fm = self.state.floating, self.floating
        _, q, u = self.model.split(self.x)
        return dict(
            t=goals["t"], object_pos=fs.p, object_quat=fs.q, contact_pos_local=fs.r,
            contact_pos_world=fs.w,
            contact_normal_world=np.einsum("tab,tjb->tja", fs.Rm, fs.n_b),
            contact_force_world=fs.f, contact_c=fs.c, contact_is_environment=fm.is_env,
            q=q, finger_of_contact=self.model.finger_of_contact,
            fingertip_contact_world=np.stack([ck.p for ck in self.state.contacts], axis=1),
            fingertip_offset_local=u, joint_torque=self.figures["joint_torque"],
            residual_force=self.post.residual_force, residual_torque=self.post.residual_torque,
            goal_pos=goals["goal_pos"], goal_quat=goals["goal_quat"])


def whole_hand_model(task: Mapping[str, Any], obj: ObjectModel,
                     goals: Mapping[str, np.ndarray], fparams: Mapping[str, Any],
                     params: Mapping[str, Any], hand: Hand, base_p: np.ndarray,
                     base_q: np.ndarray, finger_of_contact: np.ndarray,
                     floating_plan: Mapping[str, np.ndarray]) -> tuple[WholeHandModel,
                                                                       np.ndarray]:
    """The model of ``hand`` on the plan, and the plan's floating variables (xf)."""
    # the hand takes over where the fingers first touch: its fingertips, not the task's
    # points, are the first frame's contacts (a reference hand reaches a task contact only
    # approximately), so they are free here; the object's path stays held
    fm = build_model(task, obj, goals, fparams, hold_contacts=False)
    xf = plan_vector(fm, floating_plan)
    Rb = so3.to_matrix(base_q)
    side = 1.0 if float(np.mean((floating_plan["object_pos"] - base_p) @ Rb[:, 2])) >= 0 \
        else -1.0
    model = WholeHandModel(fm, hand, Rb, base_p, np.asarray(finger_of_contact, np.int64),
                           np.asarray(floating_plan["contact_c"]).copy(),
                           eps=float(params["eps"]), lam=float(params["lam"]),
                           obstacles=fixed_bodies(Rb, base_p, task.get("table"), side))
    return model, xf


def finish(model: WholeHandModel, x_solved: np.ndarray, goals: Mapping[str, np.ndarray],
           friction_margin: float = 1.0, normal_min: float = 0.0
           ) -> tuple[PostResult, np.ndarray, WholeHandState, dict, dict, bool, str]:
    """The forces of every frame re-solved exactly, in the object's friction cones and the
    fingertips' alike, the fingertips' within ``friction_margin`` of their cones where the
    frame allows (a contact that slides keeps its kinetic friction, on the cone's edge);
    then the plan's checks: (post-processing, x, state, figures, whether every bar holds,
    the bars missed)."""
    fm = model.floating
    xf1, q, u = model.split(x_solved)
    s0 = WholeHandState(model, x_solved)
    margin = np.where(sliding_steps(s0), 1.0, float(friction_margin))
    post = postprocess(fm, xf1, force_bound(fm), torque_bound(fm), fallback=False,
                       second_axes=tip_axes(model, x_solved), friction_margin=margin,
                       normal_min=normal_min, torque_map=torque_map(s0),
                       tau_max=TORQUE_SHARE * model.hand.tau_max)
    x = model.join(post.x, q, u)
    valid = check(fm, post.x, goals["goal_pos"][-1], goals["goal_quat"][-1])
    s = WholeHandState(model, x)
    series: dict = {}
    hc, rates, pen, modes = hand_checks(s), joint_rates(s), subframe_penetration(s), \
        contact_modes(s, series)
    ok, why = verdict(valid, hc, rates, pen, modes, post.infeasible_frames)
    figures = {**hc, **valid, **rates, **pen, **modes, **rolling_check(s, series),
               **grip(s), "friction_margin": float(friction_margin),
               "friction_margin_short_frames": len(post.margin_short_frames)}
    return post, x, s, figures, series, ok, why


def solve_from(model: WholeHandModel, x0: np.ndarray, goals: Mapping[str, np.ndarray],
               params: Mapping[str, Any], iterations: int,
               progress: Progress | None = None, label: str = "whole hand") -> Plan:
    """The plan solved from x0 and checked; a solve that stalls short of a valid plan gets
    the rest of its budget without the stall rule."""
    def tick(name: str) -> Progress | None:
        return None if progress is None else (lambda _, *a: progress(name, *a))

    grip_to_spare = (float(params["friction_margin"]), float(params["normal_min"]))
    res = solve(model, x0, params, iterations, progress=tick(label))
    out = finish(model, res.x, goals, *grip_to_spare)
    used: list[str] = []
    if not out[5] and res.status == "stalled" and res.iterations < iterations:
        more = solve(model, res.x,
                     {**params, "solver": {**params["solver"], "stall_window": 0}},
                     iterations - res.iterations,
                     progress=tick(f"{label}, without the stall rule"))
        res = replace(more, iterations=res.iterations + more.iterations,
                      history=res.history + more.history[1:])
        out = finish(model, res.x, goals, *grip_to_spare)
        used.append("without_stall_rule")
    post, x, s, figures, series, ok, why = out
    return Plan(model, res, post, x, s, figures, series, ok, why, used)


def plan(model: WholeHandModel, xf: np.ndarray, goals: Mapping[str, np.ndarray],
         params: Mapping[str, Any], iterations: int, key_frames: np.ndarray,
         key_q: np.ndarray, seed: int, progress: Progress | None = None) -> Plan:
    """The ``whole_hand`` stage's plan: joint trajectories started from the hand provider's
    keyframe poses; a redundant finger that falls short tries its keyframe branch too."""
    x0 = model.join(*initial_q(model, xf, key_frames, key_q, seed))
    best = solve_from(model, x0, goals, params, iterations, progress)
    if not best.ok and any(f.dof > 3 for f in model.hand.fingers):
        # a redundant finger started at another point of its self-motion than the design's,
        # unchecked against the other fingers; the second start keeps every keyframe branch
        x1 = model.join(*initial_q(model, xf, key_frames, key_q, seed, keep_branch=True))
        if not np.array_equal(x1, x0):
            second = solve_from(model, x1, goals, params, iterations, progress,
                                "whole hand, second start")
            if second.ok:
                second.start = "keyframe_branch"
                second.used = ["keyframe_branch", *second.used]
                best = second
    return best


def refit(task: Mapping[str, Any], obj: ObjectModel, goals: Mapping[str, np.ndarray],
          fparams: Mapping[str, Any], params: Mapping[str, Any], hand: Hand,
          base_p: np.ndarray, base_q: np.ndarray, nominal: Mapping[str, np.ndarray],
          iterations: int) -> Plan:
    """The whole-hand plan ``nominal`` (a whole-hand artifact's arrays) re-fitted to a
    changed ``hand`` of the same joints: warm from the nominal plan's object path, contacts,
    forces, joint trajectories and fingertip contact points, ``iterations`` at most."""
    model, xf = whole_hand_model(task, obj, goals, fparams, params, hand, base_p, base_q,
                                 nominal["finger_of_contact"], nominal)
    q = np.clip(np.asarray(nominal["q"], float), hand.q_min, hand.q_max)
    x0 = model.join(xf, q, np.asarray(nominal["fingertip_offset_local"], float))
    out = solve_from(model, x0, goals, params, iterations)
    out.start = "refit"
    return out
