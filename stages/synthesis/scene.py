"""The designed hand at the keyframes as a Foxglove scene: the hand's URDF tree on ``/tf``, its
joint angles on ``/joint_states``, the object, the keyframe contact targets and the planned
forces (stages/lib/viz/hand_scene.py)."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from stages.lib.geometry import so3
from stages.lib.hands.morphology import Hand
from stages.lib.mechanism.solve import PlanInPalm
from stages.lib.viz.hand_scene import write_scene as write_hand_scene


def write_scene(path: Path, hand: Hand, q: np.ndarray, P: PlanInPalm, shape: Any,
                base_p: np.ndarray, base_q: np.ndarray) -> int:
    Rb = so3.to_matrix(base_q)
    object_pos = P.object_p @ Rb.T + base_p
    object_quat = so3.from_matrix(np.einsum("ij,kjl->kil", Rb, P.object_R))
    targets = P.targets @ Rb.T + base_p
    forces = P.forces @ Rb.T
    fmax = max(float(np.linalg.norm(forces, axis=-1).max(initial=0.0)), 1e-9)
    # keyframes only: no joint speeds or torques to record
    return write_hand_scene(path, hand, q, P.times, shape, object_pos, object_quat, targets,
                            forces, P.c, base_p, base_q, 0.5 * shape.bounding_radius() / fmax)
