"""A hand's mechanism as a refinement searches it: each link length, each finger's base
position, each joint axis's direction and each fingertip radius within a stated bound of the
designed hand's, as one point of [0, 1]^d (0.5 everywhere is the designed hand itself).

The joints, their order, couplings and limits, and the drives stay as designed: a changed
hand is the same mechanism built a little differently, so the plan it executes is the
designed hand's plan re-fitted, not a new one.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Mapping

import numpy as np

from stages.lib.geometry import so3
from stages.lib.hands.morphology import Hand

#: a changed link or fingertip is never shorter or smaller than this (m)
SIZE_MIN = 1e-3


@dataclass(frozen=True)
class Bounds:
    """How far each quantity may move from the design: link lengths, finger base positions
    (each coordinate, palm frame) and fingertip radii in metres, joint axes in degrees (about
    two directions normal to the axis). 0 leaves that quantity as designed."""

    link_length: float = 0.0
    base_position: float = 0.0
    axis_deg: float = 0.0
    tip_radius: float = 0.0

    @classmethod
    def from_config(cls, node: Mapping[str, Any]) -> "Bounds":
        return cls(*(float(node.get(k, 0.0)) for k in
                     ("link_length", "base_position", "axis_deg", "tip_radius")))


class HandSpace:
    """The changed hands within ``bounds`` of ``hand``: ``hand_at(x)`` for a point x of
    [0, 1]^d, ``offsets(x)`` what it changes (m, or deg for an axis), ``names`` each
    coordinate's."""

    def __init__(self, hand: Hand, bounds: Bounds) -> None:
        self.base, self.bounds = hand, bounds
        names: list[str] = []
        scale: list[float] = []
        for f in hand.fingers:
            k = len(f.lengths)
            if bounds.link_length > 0:
                names += [f"{f.name}.lengths[{i}]" for i in range(k)]
                scale += [bounds.link_length] * k
            if bounds.base_position > 0:
                names += [f"{f.name}.base_pos.{a}" for a in "xyz"]
                scale += [bounds.base_position] * 3
            if bounds.axis_deg > 0:
                names += [f"{f.name}.axes[{i}].tilt{b}" for i in range(k) for b in (1, 2)]
                scale += [bounds.axis_deg] * (2 * k)
            if bounds.tip_radius > 0:
                names.append(f"{f.name}.tip_radius")
                scale.append(bounds.tip_radius)
        self.names = names
        self.scale = np.asarray(scale, float)

    @property
    def dim(self) -> int:
        return len(self.names)

    def nominal(self) -> np.ndarray:
        """The designed hand's point."""
        return np.full(self.dim, 0.5)

    def offsets(self, x: np.ndarray) -> np.ndarray:
        """Each coordinate's change from the design (m, or deg for an axis's tilt)."""
        return (2.0 * np.clip(np.asarray(x, float), 0.0, 1.0) - 1.0) * self.scale

    def hand_at(self, x: np.ndarray) -> Hand:
        if not self.changes(x):
            return self.base  # the design itself, not a renormalised copy of it
        d = self.offsets(x)
        b, k = self.bounds, 0
        fingers = []
        for f in self.base.fingers:
            n = len(f.lengths)
            lengths, base_pos, axes, tip = f.lengths.copy(), f.base_pos.copy(), f.axes.copy(), \
                f.tip_radius
            if b.link_length > 0:
                lengths = np.maximum(lengths + d[k:k + n], SIZE_MIN)
                k += n
            if b.base_position > 0:
                base_pos = base_pos + d[k:k + 3]
                k += 3
            if b.axis_deg > 0:
                tilt = np.radians(d[k:k + 2 * n]).reshape(n, 2)
                k += 2 * n
                # each axis turned about the two directions normal to it
                normal = so3.tangent_basis(axes)  # (n, 2, 3)
                rotvec = np.einsum("nb,nba->na", tilt, normal)
                axes = so3.rotate(so3.exp(rotvec), axes)
            if b.tip_radius > 0:
                tip = max(tip + float(d[k]), SIZE_MIN)
                k += 1
            fingers.append(replace(f, lengths=lengths, base_pos=base_pos, axes=axes,
                                   tip_radius=tip))
        return replace(self.base, fingers=fingers)

    def changes(self, x: np.ndarray) -> bool:
        """Whether the point changes the hand at all."""
        return bool(np.any(self.offsets(x) != 0.0))
