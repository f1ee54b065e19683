"""The response of the virtual object frame to a commanded step (Wimböck et al.'s
experiments), measured from the recorded frame, and what a second-order system with the
controller's stiffness, inertia and damping ratio predicts for it.

The step coordinate is the frame's rotation about the step's axis (the rotation vector of the
frame relative to its pose at the step, in that pose's axes), or its displacement along the
step's translation. Overshoot is the largest excursion beyond the commanded value, as a
fraction of it. Settling time is the time from the step to the last sample outside the band
(``band`` of the commanded value). The final error is the last sample's distance from the
commanded value, as a fraction of it.

The prediction for damping ratio xi < 1 and natural frequency w = sqrt(K / M):
overshoot exp(-pi xi / sqrt(1 - xi^2)), and settling into the band after
-ln(band sqrt(1 - xi^2)) / (xi w) (the envelope of the decaying oscillation).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from stages.lib.geometry import so3

#: the settling band, as a fraction of the commanded step
BAND = 0.05


def predicted_overshoot(xi: float) -> float:
    return math.exp(-math.pi * xi / math.sqrt(1.0 - xi * xi)) if xi < 1.0 else 0.0


def predicted_settling(xi: float, omega: float, band: float = BAND) -> float:
    return -math.log(band * math.sqrt(1.0 - xi * xi)) / (xi * omega)


def before(t: np.ndarray, at: float) -> int:
    """The last record before the step (the reference of every measure)."""
    return int(np.clip(np.searchsorted(t, at, side="left") - 1, 0, len(t) - 1))


def step_coordinate(t: np.ndarray, pos: np.ndarray, quat: np.ndarray, at: float,
                    rotation: np.ndarray, translation: np.ndarray) -> tuple[np.ndarray, float]:
    """The frame's coordinate along the step (rad or m) at each record, and its commanded
    value. A step with a rotation is measured as a rotation."""
    k0 = before(t, at)
    rotation, translation = np.asarray(rotation, float), np.asarray(translation, float)
    quat = so3.continuous(np.asarray(quat, float))
    if np.linalg.norm(rotation) > 0.0:
        size = float(np.linalg.norm(rotation))
        rel = so3.log(so3.mul(so3.conj(quat[k0])[None], quat))
        return rel @ (rotation / size), size
    size = float(np.linalg.norm(translation))
    return (pos - pos[k0]) @ (translation / size), size


def response(t: np.ndarray, x: np.ndarray, target: float, at: float,
             band: float = BAND) -> dict[str, float]:
    """Overshoot, settling time and final error of the step coordinate x (records at t)."""
    after = t >= at
    xs, ts = x[after], t[after]
    over = max(float(xs.max() - target), 0.0) / target
    outside = np.flatnonzero(np.abs(xs - target) > band * target)
    settle = float(ts[outside[-1]] - at) if len(outside) else 0.0
    if len(outside) and outside[-1] == len(xs) - 1:
        settle = math.inf
    return {"overshoot": over, "settling_time": settle,
            "final_error": float(abs(xs[-1] - target) / target)}


def report(sim: dict[str, np.ndarray], step: Any, xi: float, K: np.ndarray
           ) -> dict[str, float]:
    """The step's response measured from the recorded virtual frame, beside the second-order
    prediction, and the coupling Wimböck et al. report: how much the other impedance quantity
    changes during the step, and what is left of the stepped one at the end. The prediction
    takes the stiffness K (6,: translation, rotation, virtual frame axes) and the recorded
    inertia of the shaped coordinates just before the step, both along the step's axis."""
    t = sim["t"]
    x, target = step_coordinate(t, sim["controller_frame_pos"], sim["controller_frame_quat"],
                                step.at, step.rotation, step.translation)
    out = response(t, x, target, step.at)
    k0 = before(t, step.at)
    lam = sim["controller_inertia"][k0]
    rotating = np.linalg.norm(step.rotation) > 0.0
    if rotating:
        e, off = step.rotation / np.linalg.norm(step.rotation), 3
    else:  # a world translation, in the frame's axes
        R0 = so3.to_matrix(sim["controller_frame_quat"][k0])
        e, off = R0.T @ (step.translation / np.linalg.norm(step.translation)), 0
    w = e * e
    omega = math.sqrt(float(w @ K[off:off + 3]) / float(w @ lam[off:off + 3]))
    stepped, other = ("m_O", "f_O") if rotating else ("f_O", "m_O")
    o = sim[f"controller_{other}"]
    out.update({
        "target": target,
        "overshoot_predicted": predicted_overshoot(xi),
        "settling_time_predicted": predicted_settling(xi, omega),
        "natural_frequency": omega,
        f"{other}_change_max": float(np.linalg.norm(o - o[k0], axis=1).max()),
        f"{stepped}_final": float(np.linalg.norm(sim[f"controller_{stepped}"][-1])),
    })
    return out
