"""Geometric checks of a task before any computation (named in the DAG's validators)."""
from __future__ import annotations

import numpy as np
from omegaconf import DictConfig, OmegaConf

from pipeline.errors import ConfigError
from pipeline.schema import MESH_SAYS
from stages.lib.geometry.shapes import make_shape
from stages.lib.tasks.model import hand_contact_count

#: initial contacts must lie on the object surface within this distance (m)
SURFACE_TOL = 1e-3


def check_task(cfg: DictConfig) -> None:
    task = OmegaConf.to_container(cfg.task, resolve=True)
    obj = OmegaConf.to_container(cfg.object, resolve=True)
    try:
        shape = make_shape(obj)
    except (OSError, ValueError) as exc:
        raise ConfigError("object.mesh", f"cannot be read as a triangle mesh ({exc}); "
                          + MESH_SAYS, obj.get("mesh")) from None
    if task.get("contacts") == "auto":
        if task.get("n_contacts") is None:
            raise ConfigError("task.n_contacts", "required with task.contacts: auto (how many "
                              "fingertip contacts to choose, 2 to 8)")
    elif task.get("n_contacts") is not None:
        raise ConfigError("task.n_contacts", "only with task.contacts: auto (the given "
                          f"contacts are {len(task.get('contacts') or [])})",
                          task["n_contacts"])
    for key in ("contacts", "environment_contacts"):
        pts = task.get(key) or []
        if not pts or pts == "auto":
            continue
        d = shape.signed_distance(np.asarray(pts, dtype=float))
        for i, di in enumerate(np.atleast_1d(d)):
            if abs(di) > SURFACE_TOL:
                raise ConfigError(
                    f"task.{key}[{i}]",
                    f"must lie on the {obj['shape']} surface within {SURFACE_TOL * 1e3:g} mm "
                    f"(object frame{_origin(shape)}); it is {di * 1e3:.2f} mm "
                    + ("outside" if di > 0 else "inside"), pts[i])
    if task.get("table") is not None:
        # the object must not start below the table
        from stages.lib.tasks.model import start_quat
        from stages.lib.geometry import so3

        env = np.asarray(task.get("environment_contacts") or [], dtype=float).reshape(-1, 3)
        if len(env):
            z = (np.asarray(task["start"]["pos"]) + so3.rotate(start_quat(task["start"]),
                                                             env))[:, 2]
            low = float(np.min(z - task["table"]["height"]))
            if low < -SURFACE_TOL:
                raise ConfigError("task.start.pos", "environment contacts start "
                                  f"{-low * 1e3:.2f} mm below the table", task["start"]["pos"])


def _origin(shape: object) -> str:
    """Where a mesh's object frame is: contacts given in the file's coordinates miss it."""
    c = getattr(shape, "centroid_in_file", None)
    if c is None:
        return ""
    at = ", ".join(f"{v:.4g}" for v in np.where(np.abs(c) < 1e-9, 0.0, c))
    return (f"; the mesh is re-centred on its centroid, at ({at}) m in the file after "
            f"object.mesh_scale, and reaches {shape.bounding_radius() * 1e3:.6g} mm from it")


def check_inertia(cfg: DictConfig) -> None:
    """A given inertia is a rigid body's: symmetric, positive definite, and its principal
    moments obey the triangle inequality (I1 + I2 >= I3 for every ordering)."""
    inertia = OmegaConf.to_container(cfg.object, resolve=True).get("inertia")
    if inertia is None:
        return
    a = np.asarray(inertia, dtype=float)
    if a.size == 3:
        moments = a
    else:
        m = a.reshape(3, 3)
        scale = max(float(np.abs(m).max()), 1e-300)
        if np.abs(m - m.T).max() > 1e-9 * scale:
            raise ConfigError("object.inertia", "a 3x3 inertia must be symmetric "
                              "(row-major, object frame, kg m^2)", inertia)
        moments = np.linalg.eigvalsh(m)
    if np.any(moments <= 0):
        raise ConfigError("object.inertia", "must be positive definite (every principal "
                          f"moment > 0; they are {np.array2string(moments, precision=4)})",
                          inertia)
    s = np.sort(moments)
    if s[0] + s[1] < s[2] * (1 - 1e-9):
        raise ConfigError("object.inertia", "principal moments must satisfy the triangle "
                          f"inequality I1 + I2 >= I3 (they are {np.array2string(s, precision=4)})",
                          inertia)


def frames_of(task: dict, dt: float) -> int:
    """Frames of the motion at time step ``dt`` (as :func:`stages.lib.tasks.motion.expand`)."""
    return 1 + sum(max(1, int(round(float(seg["duration"]) / dt))) for seg in task["motion"])


def check_size(cfg: DictConfig) -> None:
    """The plan's size within ``profile.limits`` and a time step no longer than the shortest
    segment, checked before anything runs."""
    from stages.params import limits

    lim = limits(cfg)
    task = OmegaConf.to_container(cfg.task, resolve=True)
    profile = OmegaConf.to_container(cfg.profile, resolve=True)
    scale = float((profile.get("motion") or {}).get("dt_scale", 1.0))
    dt = float(task["dt"]) * scale
    shortest = min(float(seg["duration"]) for seg in task["motion"])
    where = "task.dt" + (f" x profile.motion.dt_scale {scale:g}" if scale != 1.0 else "")
    if dt > shortest * (1 + 1e-9):
        raise ConfigError("task.dt", f"the time step ({where} = {dt:g} s) must be no longer "
                          f"than the shortest motion segment ({shortest:g} s)", task["dt"])
    total = sum(float(seg["duration"]) for seg in task["motion"])
    frames = frames_of(task, dt)
    if frames > lim.max_frames:
        raise ConfigError("task.dt", f"the motion ({total:g} s at {where} = {dt:g} s) has "
                          f"{frames} frames; at most profile.limits.max_frames = "
                          f"{lim.max_frames}", task["dt"])
    hand = OmegaConf.to_container(cfg.hand, resolve=True) if cfg.get("hand") else {}
    n_hand = hand_contact_count(task)
    n_env = len(task.get("environment_contacts") or [])
    if hand.get("kind") == "reference":
        if hand.get("builder") == "dh":
            nq = 5 * len(hand.get("digits") or {})
        else:
            nq = sum(len(f.get("axes") or []) for f in hand.get("fingers") or [])
    else:
        syn = (OmegaConf.to_container(cfg.stage, resolve=True).get("synthesis") or {})
        nq = n_hand * int(syn.get("max_joints", 5))
    # object pose, and per contact a force, a position and its contact invariant
    per_frame = 7 + 7 * (n_hand + n_env) + nq
    if frames * per_frame > lim.max_variables:
        raise ConfigError("task.contacts", f"{frames} frames x about {per_frame} variables "
                          f"per frame = {frames * per_frame} variables in one solve; at most "
                          f"profile.limits.max_variables = {lim.max_variables}", n_hand)
