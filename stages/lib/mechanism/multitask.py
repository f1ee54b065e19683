"""One hand for several tasks (the journal version of Hazard et al.: one hand built for
several distinct tasks).

The tasks' floating plans, each at its own keyframes in the palm frame, are put one after
another with a pause of GAP seconds between two tasks, so that one synthesis solve designs
one morphology (finger bases, joint axes, segment lengths, and the joints the design loop
grows on the shared fingers) with each task's own joint poses and contact points; the pause
keeps the speed and smoothness terms from coupling the last keyframe of one task with the
first of the next. Finger i serves, in every task, the contact matched to the one it serves
in the first task (by their mean positions in the palm frame, an assignment problem). Each
task keeps its own object, and its table if it has one, as obstacles; at another task's
keyframes they are moved out of reach (FAR), so every keyframe sees only its own task's.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from stages.lib.hands import collision as col
from stages.lib.mechanism.collision_term import Obstacle
from stages.lib.mechanism.solve import (Attempt, PlanInPalm, design_loop, palm_side, plan_in_palm,
                                 select_keyframes)

#: seconds between the last keyframe of a task and the first of the next
GAP = 100.0
#: metres: where a task's object and table are at the other tasks' keyframes
FAR = 1.0e3


@dataclass
class TaskPlan:
    """A task's floating plan and what its design needs besides."""

    name: str
    plan: Mapping[str, np.ndarray]  # the floating stage's arrays
    shape: Any
    table: Mapping[str, Any] | None
    base_p: np.ndarray
    base_q: np.ndarray
    mass: float
    gravity: float


@dataclass
class Combined:
    P: PlanInPalm  # every task's keyframes, one after another
    obstacles: list[Obstacle]
    spans: list[tuple[int, int]]  # each task's keyframes: P's rows [start, end)
    order: list[np.ndarray]  # per task: its hand contact that finger i serves
    keyframes: list[PlanInPalm]  # each task's own, in its contacts' order


def match(first: PlanInPalm, other: PlanInPalm) -> np.ndarray:
    """order[i]: the contact of ``other`` that the finger serving contact i of ``first``
    serves, nearest by mean position over the keyframes where each is active."""
    from scipy.optimize import linear_sum_assignment

    def means(P: PlanInPalm) -> np.ndarray:
        w = (P.c > 0.5).astype(float) + 1e-9
        return np.einsum("kn,kni->ni", w, P.targets) / w.sum(axis=0)[:, None]

    a, b = means(first), means(other)
    cost = np.linalg.norm(a[:, None] - b[None], axis=2)
    rows, cols = linear_sum_assignment(cost)
    return cols[np.argsort(rows)]


def _reorder(P: PlanInPalm, order: np.ndarray) -> PlanInPalm:
    return PlanInPalm(P.frames, P.times, P.targets[:, order], P.normals[:, order],
                      P.forces[:, order], P.c[:, order], P.object_R, P.object_p, P.base_R,
                      P.base_p)


def combine(tasks: Sequence[TaskPlan], keyframes: int | str) -> Combined:
    """The tasks' keyframes (at least ``keyframes`` per task, or ``"all"``: every frame) as
    one plan, and the obstacles of every keyframe."""
    own = []
    for t in tasks:
        hand = ~np.asarray(t.plan["contact_is_environment"], bool)
        c = np.asarray(t.plan["contact_c"])[:, hand]
        frames = select_keyframes(c, len(c) if keyframes == "all" else int(keyframes))
        own.append(plan_in_palm(t.plan, t.base_p, t.base_q, frames))
    n = {P.targets.shape[1] for P in own}
    if len(n) != 1:
        raise ValueError("the tasks have different numbers of hand contacts "
                         f"({', '.join(f'{t.name}: {P.targets.shape[1]}' for t, P in zip(tasks, own))})")
    sides = {palm_side(P) for P in own}
    if len(sides) != 1:
        raise ValueError("the objects are on different sides of the palm in different tasks")
    order = [np.arange(own[0].targets.shape[1])] + [match(own[0], P) for P in own[1:]]
    own = [_reorder(P, o) for P, o in zip(own, order)]
    spans, times, start, offset = [], [], 0, 0.0
    for P in own:
        spans.append((start, start + len(P.times)))
        start += len(P.times)
        times.append(P.times - P.times[0] + offset)
        offset = times[-1][-1] + GAP
    cat = lambda name: np.concatenate([getattr(P, name) for P in own])  # noqa: E731
    P = PlanInPalm(cat("frames"), np.concatenate(times), cat("targets"), cat("normals"),
                   cat("forces"), cat("c"), cat("object_R"), cat("object_p"), own[0].base_R,
                   own[0].base_p)
    K = len(P.times)
    eye = np.broadcast_to(np.eye(3), (K, 3, 3))
    side = sides.pop()
    n_palm = np.array([0.0, 0.0, side])
    obst = [Obstacle("palm", col.halfspace(n_palm, 0.0), eye, np.zeros((K, 3)),
                     plane=(n_palm, 0.0))]
    for t, (a, b) in zip(tasks, spans):
        R = np.array(eye)
        p = np.tile([FAR, 0.0, 0.0], (K, 1))
        R[a:b], p[a:b] = P.object_R[a:b], P.object_p[a:b]
        obst.append(Obstacle("object", col.object_geometry(t.shape), R, p,
                             radius=t.shape.bounding_radius()))
        if t.table is not None:
            nt = P.base_R.T @ np.array([0.0, 0.0, 1.0])
            off = float(t.table["height"]) - float(P.base_p[2])
            shift = np.tile(-FAR * nt, (K, 1))
            shift[a:b] = 0.0
            # no broad-phase plane: the solid moves away at the other tasks' keyframes
            obst.append(Obstacle("table", col.halfspace(nt, off), eye, shift))
    return Combined(P, obst, spans, order, own)


def design(tasks: Sequence[TaskPlan], params: Mapping[str, Any], keyframes: int | str,
           palm_radius: float, seed: int, iteration_scale: float,
           mapper: Callable | None = None, log: Callable[[str], None] | None = None
           ) -> tuple[Attempt, list[Attempt], Combined]:
    """The design loop over every task's keyframes at once."""
    comb = combine(tasks, keyframes)
    force_scale = max(max(t.mass * t.gravity for t in tasks),
                      float(np.abs(comb.P.forces).max()), 1e-3)
    best, attempts = design_loop(comb.P, tasks[0].shape, None, params, palm_radius,
                                 force_scale, seed, iteration_scale, mapper=mapper, log=log,
                                 obst=comb.obstacles)
    return best, attempts, comb
