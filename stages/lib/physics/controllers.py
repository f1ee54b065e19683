"""Controllers of the simulated hand: each maps (time, scene) to a torque per hand coordinate.

``Track``: joint-space PD on the whole-hand plan's q(t), with feedforward of the plan's joint
torques (J^T f of its contact forces), of the drives' inertia times the planned acceleration,
and of gravity and velocity-dependent forces (MuJoCo's bias forces). The plan is linear in
time between its frames; its speed and acceleration are those of the frames' finite
differences.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from stages.lib.physics.loop import step_grid, step_index
from stages.lib.physics.object_feedback import ObjectFeedback


class Plan:
    """A trajectory sampled at frames t (T,), linear in between: values (T, n)."""

    def __init__(self, t: np.ndarray, x: np.ndarray):
        self.t = np.asarray(t, dtype=float)
        self.x = np.asarray(x, dtype=float)
        dt = np.diff(self.t)
        self.v = np.diff(self.x, axis=0) / dt[:, None]  # per interval
        # acceleration per frame (central differences of the interval speeds)
        a = np.zeros_like(self.x)
        if len(dt) > 1:
            a[1:-1] = np.diff(self.v, axis=0) / (0.5 * (dt[1:] + dt[:-1]))[:, None]
        self.a = a

    def sample(self, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``at`` at every time of ts (K,), at once: values, speeds, accelerations (K, n)."""
        ts = np.asarray(ts, dtype=float)
        n = self.x.shape[1]
        if len(self.t) < 2:
            return (np.repeat(self.x[:1], len(ts), 0), np.zeros((len(ts), n)),
                    np.zeros((len(ts), n)))
        k = np.clip(np.searchsorted(self.t, ts, side="right") - 1, 0, len(self.t) - 2)
        s = ((ts - self.t[k]) / (self.t[k + 1] - self.t[k]))[:, None]
        inside = ((ts > self.t[0]) & (ts < self.t[-1]))[:, None]
        x = np.where(inside, (1.0 - s) * self.x[k] + s * self.x[k + 1],
                     np.where(ts[:, None] <= self.t[0], self.x[0], self.x[-1]))
        v = np.where(inside, self.v[k], 0.0)
        a = np.where(inside, (1.0 - s) * self.a[k] + s * self.a[k + 1], 0.0)
        return x, v, a

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Value, speed and acceleration at time t (held beyond the ends)."""
        if t <= self.t[0]:
            return self.x[0], np.zeros(self.x.shape[1]), np.zeros(self.x.shape[1])
        if t >= self.t[-1]:
            return self.x[-1], np.zeros(self.x.shape[1]), np.zeros(self.x.shape[1])
        k = int(np.searchsorted(self.t, t, side="right")) - 1
        s = (t - self.t[k]) / (self.t[k + 1] - self.t[k])
        x = (1.0 - s) * self.x[k] + s * self.x[k + 1]
        a = (1.0 - s) * self.a[k] + s * self.a[k + 1]
        return x, self.v[k], a


@dataclass
class Track:
    """tau = kp (q_ref - q) + kd (qd_ref - qd) + tau_plan + M_drive qdd_ref + bias."""

    q: Plan
    tau: Plan
    kp: np.ndarray  # (nq,) N m / rad
    kd: np.ndarray  # (nq,) N m s / rad
    inertia: np.ndarray  # (nq,) kg m^2: each coordinate's diagonal of the mass matrix
    #: plan frames where no internal squeeze was found (None: no squeeze asked for)
    squeeze_infeasible: int | None = None
    #: object-pose feedback (None: the fingers follow the plan whatever the object does)
    feedback: ObjectFeedback | None = None

    name = "track"

    #: the plan's terms at every simulation step, sampled once (the loop's hot path): the
    #: step (s), q_ref, qd_ref, and the fed-forward torque (plan torques and drive inertia)
    _grid: tuple[float, np.ndarray, np.ndarray, np.ndarray] | None = None

    @classmethod
    def from_plan(cls, scene: Any, t: np.ndarray, q: np.ndarray, tau: np.ndarray,
                  params: Mapping[str, Any]) -> "Track":
        """Gains from ``params``: kp is the torque limit over ``full_torque_error`` (rad), kd
        critically damps (``damping_ratio``) each coordinate's diagonal inertia at q[0]."""
        tau_max = scene.hand.tau_max
        kp = tau_max / float(params["full_torque_error"])
        M = scene.coordinate_inertia(q[0])
        kd = 2.0 * float(params["damping_ratio"]) * np.sqrt(kp * M)
        return cls(Plan(t, q), Plan(t, tau), kp, kd, M)

    def reference(self, t: float, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q_ref, qd_ref and the fed-forward torque at t, from the plan sampled once at every
        step dt over its span (times off that grid are interpolated as they come)."""
        if self._grid is None or self._grid[0] != dt:
            ts = step_grid(self.q.t[-1], dt)
            q, qd, qdd = self.q.sample(ts)
            self._grid = (dt, q, qd, self.tau.sample(ts)[0] + self.inertia * qdd)
        k = step_index(t, dt, len(self._grid[1]))
        if k is not None:
            return self._grid[1][k], self._grid[2][k], self._grid[3][k]
        q_ref, qd_ref, qdd_ref = self.q.at(t)
        return q_ref, qd_ref, self.tau.at(t)[0] + self.inertia * qdd_ref

    def __call__(self, t: float, scene: Any) -> np.ndarray:
        q_ref, qd_ref, ff = self.reference(t, float(scene.model.opt.timestep))
        q, qd = scene.hand_q()
        tau = (self.kp * (q_ref - q) + self.kd * (qd_ref - qd) + ff + scene.hand_bias())
        if self.feedback is not None:
            tau = tau + self.feedback.torques(t, scene)
        return tau

    @property
    def last(self) -> dict[str, np.ndarray]:
        """What the loop records of the controller: the corrective wrench, if any."""
        return {} if self.feedback is None else {"feedback_wrench": self.feedback.last_wrench}

