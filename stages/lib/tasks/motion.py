"""Motion segments chained one after another, expanded into goal poses at a time step.

Segment types (``task.motion[i].type``): ``translate`` (by ``delta``, world), ``rotate``
(``angle_deg`` about ``axis`` through ``point``, world), ``circle`` (radius, plane
``normal``), ``hemisphere`` (a sweep over a hemisphere of ``radius`` about ``normal``),
``hold``, and ``ee_path`` (the task's ``ce_point`` follows waypoints, for drawing). Each
segment starts where the previous one ended, so a chain is continuous in pose.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from stages.lib.geometry import so3
from stages.lib.tasks.model import start_quat

#: segment types whose every frame is a goal unless ``track`` says otherwise
PATH_TYPES = ("circle", "hemisphere", "ee_path")


@dataclass
class GoalPath:
    """Goal poses of the object over time (world frame)."""

    t: np.ndarray  # (T,)
    pos: np.ndarray  # (T, 3)
    quat: np.ndarray  # (T, 4), sign-continuous
    goal_mask: np.ndarray  # (T,) frames where the pose is a task goal
    segment: np.ndarray  # (T,) index of the segment a frame belongs to (-1: the start)
    ce_point_local: np.ndarray  # (3,) the tracked object point (zeros if none)
    ce_target: np.ndarray  # (T, 3) where the tracked point should be (world)
    ce_mask: np.ndarray  # (T,) frames with a ce target

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0]) if len(self.t) > 1 else 0.0

    def velocity(self) -> np.ndarray:
        return np.gradient(self.pos, self.dt, axis=0)

    def acceleration(self) -> np.ndarray:
        return np.gradient(self.velocity(), self.dt, axis=0)

    def angular_velocity(self) -> np.ndarray:
        return so3.angular_velocity(self.quat, self.dt)

    def angular_acceleration(self) -> np.ndarray:
        return so3.angular_acceleration(self.quat, self.dt)

    def arrays(self) -> dict[str, np.ndarray]:
        return {"t": self.t, "goal_pos": self.pos, "goal_quat": self.quat,
                "goal_mask": self.goal_mask, "goal_segment": self.segment,
                "ce_point_local": self.ce_point_local, "ce_target_world": self.ce_target,
                "ce_mask": self.ce_mask}


def time_profile(tau: np.ndarray, kind: str) -> np.ndarray:
    """s(tau) on [0, 1]: linear, or quintic with zero velocity and acceleration at the ends."""
    if kind == "linear":
        return tau
    return tau**3 * (10 - 15 * tau + 6 * tau**2)


def _unit(v: Sequence[float]) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def _plane_basis(normal: Sequence[float], start_dir: Sequence[float] | None):
    n = _unit(normal)
    if start_dir is not None:
        u = np.asarray(start_dir, dtype=float)
        u = u - np.dot(u, n) * n
        if np.linalg.norm(u) < 1e-9:
            raise ValueError("start_dir is parallel to normal")
        u = u / np.linalg.norm(u)
    else:
        u = so3.perpendicular(n)
    return n, u, np.cross(n, u)


def segment_poses(seg: Mapping[str, Any], s: np.ndarray, p0: np.ndarray, q0: np.ndarray,
                  ce_local: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Poses at progress values s in [0, 1] of one segment starting at (p0, q0)."""
    kind = seg["type"]
    n = len(s)
    if kind == "hold":
        return np.tile(p0, (n, 1)), np.tile(q0, (n, 1))
    if kind == "translate":
        return p0 + s[:, None] * np.asarray(seg["delta"], dtype=float), np.tile(q0, (n, 1))
    if kind == "rotate":
        axis = _unit(seg["axis"])
        pivot = p0 if seg.get("point") is None else np.asarray(seg["point"], dtype=float)
        R = so3.from_axis_angle(axis, s * np.radians(seg["angle_deg"]))
        return pivot + so3.rotate(R, p0 - pivot), so3.mul(R, q0)
    if kind == "circle":
        nrm, u, v = _plane_basis(seg["normal"], seg.get("start_dir"))
        r = float(seg["radius"])
        centre = p0 - r * u
        phi = 2 * np.pi * float(seg.get("turns", 1.0)) * s
        pos = centre + r * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v)
        return pos, np.tile(q0, (n, 1))
    if kind == "hemisphere":
        nrm, u, v = _plane_basis(seg["normal"], seg.get("start_dir"))
        r = float(seg["radius"])
        centre = p0 - r * nrm  # the object starts at the pole
        e_min = np.radians(float(seg.get("min_elevation_deg", 30.0)))
        elev = np.pi / 2 - (np.pi / 2 - e_min) * np.sin(np.pi * s)
        az = np.radians(float(seg.get("sweep_deg", 180.0))) * s
        horiz = np.cos(az)[:, None] * u + np.sin(az)[:, None] * v
        pos = centre + r * (np.cos(elev)[:, None] * horiz + np.sin(elev)[:, None] * nrm)
        return pos, np.tile(q0, (n, 1))
    if kind == "ee_path":
        tip0 = p0 + so3.rotate(q0, ce_local)
        pts = np.vstack([tip0, np.asarray(seg["points"], dtype=float)])
        lengths = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        cum = np.concatenate([[0.0], np.cumsum(lengths)])
        total = cum[-1]
        if total <= 0:
            tips = np.tile(tip0, (n, 1))
        else:
            arc = s * total
            k = np.clip(np.searchsorted(cum, arc, side="right") - 1, 0, len(lengths) - 1)
            frac = np.where(lengths[k] > 0, (arc - cum[k]) / np.where(lengths[k] > 0,
                                                                     lengths[k], 1.0), 0.0)
            tips = pts[k] + frac[:, None] * (pts[k + 1] - pts[k])
        return tips - so3.rotate(q0, ce_local), np.tile(q0, (n, 1))
    raise ValueError(f"unknown segment type {kind!r}")


def expand(task: Mapping[str, Any], dt_scale: float = 1.0) -> GoalPath:
    """The task's goal poses at its time step (times ``dt_scale``).

    Each segment takes round(duration / dt) steps (at least one); its end frame is a goal
    keyframe, and with ``track`` (default for paths) every frame of it is a goal.
    """
    dt = float(task["dt"]) * float(dt_scale)
    p = np.asarray(task["start"]["pos"], dtype=float)
    q = start_quat(task["start"])
    ce_local = np.asarray(task.get("ce_point") or [0.0, 0.0, 0.0], dtype=float)
    pos, quat, mask, seg_ids, ce_mask = [p], [q], [False], [-1], [False]
    for i, seg in enumerate(task["motion"]):
        steps = max(1, int(round(float(seg["duration"]) / dt)))
        tau = np.arange(1, steps + 1) / steps
        s = time_profile(tau, seg.get("profile", "smooth"))
        P, Q = segment_poses(seg, s, p, q, ce_local)
        track = seg.get("track")
        if track is None:
            # the task says how the object moves: every frame of the segment is commanded,
            # not only its end (``track: false`` leaves the way there to the plan)
            track = True
        m = np.full(steps, bool(track))
        m[-1] = True
        pos.extend(P)
        quat.extend(Q)
        mask.extend(m)
        seg_ids.extend([i] * steps)
        ce_mask.extend([seg["type"] == "ee_path"] * steps)
        p, q = P[-1], Q[-1]
    pos_a = np.asarray(pos)
    quat_a = so3.continuous(so3.normalize(np.asarray(quat)))
    ce_m = np.asarray(ce_mask, dtype=bool)
    if ce_m.any():  # the start of a drawing segment is where the tip already is
        ce_m[:-1] |= ce_m[1:]
    ce_target = pos_a + so3.rotate(quat_a, ce_local)
    T = len(pos_a)
    return GoalPath(t=np.arange(T) * dt, pos=pos_a, quat=quat_a,
                    goal_mask=np.asarray(mask, dtype=bool),
                    segment=np.asarray(seg_ids, dtype=np.int64), ce_point_local=ce_local,
                    ce_target=ce_target, ce_mask=ce_m)
