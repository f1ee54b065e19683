"""A task's floating-contact model, built from the motion stage's goal path, and the
solver's view of its variables (bounds and typical magnitudes)."""
from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from stages.lib.floating_model.problem import FloatingModel
from stages.lib.tasks.model import ObjectModel, gravity_vector


def build_model(task: Mapping[str, Any], obj: ObjectModel, goals: Mapping[str, np.ndarray],
                params: Mapping[str, Any], hold_contacts: bool = True) -> FloatingModel:
    """The floating model of a task, from the motion stage's goal path. With ``hold_path``
    the object's pose is held at every goal frame and, with ``hold_contacts`` too, the first
    frame's contacts where the task puts them."""
    contacts = np.asarray(task["contacts"], dtype=float).reshape(-1, 3)
    env = np.asarray(task.get("environment_contacts") or [], dtype=float).reshape(-1, 3)
    table = task.get("table")
    if len(env) and table is None:
        raise ValueError("environment_contacts need a table")
    t = goals["t"]
    dt = float(t[1] - t[0])
    goal_frames = np.flatnonzero(goals["goal_mask"])
    goal_frames = np.union1d([0], goal_frames)  # the start pose is held
    ce_frames = np.flatnonzero(goals["ce_mask"])
    mu = np.concatenate([np.full(len(contacts), float(task["mu"])),
                         np.full(len(env), float(table["mu"]) if table else 1.0)])
    fscale = force_scale(obj.mass, gravity_vector(task), goals)
    hold = bool(params.get("hold_path", True))
    return FloatingModel(
        shape=obj.shape, mass=obj.mass, inertia=obj.inertia, gravity=gravity_vector(task),
        dt=dt, q_ref=goals["goal_quat"].copy(), n_hand=len(contacts), n_env=len(env), mu=mu,
        table_height=float(table["height"]) if table else 0.0, goal_frames=goal_frames,
        goal_pos=goals["goal_pos"][goal_frames], goal_quat=goals["goal_quat"][goal_frames],
        rot_scale=float(params["rot_scale"]), ce_frames=ce_frames,
        ce_point=goals["ce_point_local"], ce_target=goals["ce_target_world"][ce_frames],
        alpha=float(params["alpha"]) / fscale, eta=float(params["eta"]),
        eps_f=float(params["eps_f"]) * fscale, force_scale=fscale,
        held_frames=goal_frames if hold else goal_frames[:0],
        initial_contacts=np.vstack([contacts, env]) if hold and hold_contacts
        else np.zeros((0, 3)))


def force_scale(mass: float, gravity: np.ndarray, goals: Mapping[str, np.ndarray]) -> float:
    """The size of the forces of a task (N): the larger of the weight and the peak inertial
    load of the goal path. Friction sharpening and force smoothing are relative to it, so that
    a 5 g pencil and a 100 g ball see the same cone penalty."""
    acc = np.linalg.norm(goals["goal_acc"], axis=1).max() if "goal_acc" in goals else 0.0
    return float(max(mass * np.linalg.norm(gravity), mass * acc, 1e-4))


def bounds(model: FloatingModel) -> tuple[np.ndarray, np.ndarray]:
    """c in [0, 1]; on the held frames the pose is the commanded one (lower = upper: the
    solver holds those variables), with the reference orientation at the goal, so the
    rotation vector is zero there."""
    L = model.layout
    lo = np.full(L.n, -np.inf)
    hi = np.full(L.n, np.inf)
    held = np.asarray(model.held_frames, dtype=np.int64)
    if len(held):
        where = np.searchsorted(model.goal_frames, held)
        pos = model.goal_pos[where]
        for k in range(3):
            lo[L.P(held) + k] = hi[L.P(held) + k] = pos[:, k]
            lo[L.D(held) + k] = hi[L.D(held) + k] = 0.0
    if len(model.initial_contacts):
        # the first frame's contacts are where the task puts them: without this the whole
        # contact trajectory can slide together (at no contact speed) to where the object is
        # cradled rather than grasped
        first = L.R(np.zeros(model.N, dtype=np.int64), np.arange(model.N))
        for k in range(3):
            lo[first + k] = hi[first + k] = model.initial_contacts[:, k]
    t, j = np.meshgrid(np.arange(model.T), np.arange(model.N), indexing="ij")
    ci = L.C(t.ravel(), j.ravel())
    lo[ci], hi[ci] = 0.0, 1.0
    return lo, hi


def variable_scale(model: FloatingModel) -> np.ndarray:
    """Typical magnitudes: positions a tenth of the object, rotations 0.1 rad, forces the
    task's force scale, contact points a tenth of the object, c one."""
    L = model.layout
    size = model.shape.bounding_radius()
    T, N = model.T, model.N
    return L.join(np.full((T, 3), 0.1 * size), np.full((T, 3), 0.1),
                  np.full((T, N, 3), model.force_scale), np.full((T, N, 3), 0.1 * size),
                  np.ones((T, N)))
