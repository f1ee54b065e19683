"""A hand's mirror image: the left hand from the right (003 models both).

The mirror is the reflection ``M = I - 2 n n^T`` of the palm frame through the plane with
normal ``n`` (the palm's x axis by default: the digits spread along x). A reflection is not a
rotation, so a link's frame cannot simply be reflected; each mirrored frame is
``M R F``, with ``F = diag(1, 1, -1)`` a reflection in the link's own frame that keeps its x
axis (the axis every link extends along, and the fingertip hemisphere's). Then, for a joint
about ``a`` turned by ``q``,

    M R Rot(a, q) F = (M R F) (F Rot(a, q) F) = (M R F) Rot(-F a, q),

so the mirrored finger has axes ``-F a``, the same lengths, limits and couplings, and at the
same coordinates q its every point is the reflection of the original's: flexion is positive
on both hands (the joint axes' handedness kept), and q means the same posture.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from stages.lib.geometry import so3
from stages.lib.hands.morphology import Finger, Hand

#: the human hand's sides mirror through the palm's yz plane (its digits spread along x)
SIDE_NORMAL = (1.0, 0.0, 0.0)
#: the reflection in a link's own frame that keeps its x axis
LOCAL = np.diag([1.0, 1.0, -1.0])


def reflection(normal: np.ndarray) -> np.ndarray:
    """``I - 2 n n^T`` for the plane through the origin with this normal."""
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    return np.eye(3) - 2.0 * np.outer(n, n)


def mirror_finger(f: Finger, M: np.ndarray) -> Finger:
    R = M @ so3.to_matrix(f.base_quat) @ LOCAL
    return replace(f, base_pos=M @ f.base_pos, base_quat=so3.from_matrix(R),
                   axes=-(f.axes @ LOCAL))


def mirror_hand(hand: Hand, normal: np.ndarray = SIDE_NORMAL,
                name: str | None = None) -> Hand:
    """The hand reflected through the palm-frame plane with this normal."""
    M = reflection(np.asarray(normal, dtype=float))
    return replace(hand, name=name or hand.name,
                   fingers=[mirror_finger(f, M) for f in hand.fingers])
