"""Finger assignment: which finger of a hand makes which of a task's hand contacts."""
from __future__ import annotations

import numpy as np

from stages.lib.hands.analysis import track_ik
from stages.lib.hands.kinematics import finger_fk
from stages.lib.hands.morphology import Hand


def assign_fingers(hand: Hand, targets: np.ndarray, seed: int) -> tuple[np.ndarray,
                                                                         np.ndarray,
                                                                         np.ndarray]:
    """Which finger makes which contact (targets (N_h, 3) tip centres, palm frame): the
    assignment with the least total IK miss (Hungarian). Returns the finger of each contact,
    the miss of each (m) and the joint pose reaching them."""
    from scipy.optimize import linear_sum_assignment

    rng = np.random.default_rng(seed)
    slices = hand.q_slices()
    miss = np.zeros((len(targets), len(hand.fingers)))
    poses = {}
    for i, f in enumerate(hand.fingers):
        for j, tgt in enumerate(targets):
            qi = track_ik(f, tgt[None], rng, q_start=0.5 * (f.q_min + f.q_max), restarts=12)[0]
            poses[i, j] = qi
            miss[j, i] = float(np.linalg.norm(finger_fk(f, qi[None]).tip[0] - tgt))
    if len(targets) > len(hand.fingers):
        raise ValueError(f"the task has {len(targets)} hand contacts and the hand "
                         f"{len(hand.fingers)} fingers")
    rows, cols = linear_sum_assignment(miss)
    q = np.zeros(hand.nq)
    for i, (f, s) in enumerate(zip(hand.fingers, slices)):
        q[s] = np.clip(0.0, f.q_min, f.q_max)
    finger = np.zeros(len(targets), dtype=np.int64)
    for j, i in zip(rows, cols):
        finger[j] = i
        q[slices[i]] = poses[i, j]
    return finger, miss[rows, cols], q
