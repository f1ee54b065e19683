"""Schemas of the ``hand`` config node, checked by :mod:`stages.lib.hands.validate`.

Lengths in m, angles in rad (in degrees where a key or ``limits_deg: true`` says so), torques
in N m, speeds in rad/s, accelerations in rad/s^2, densities in kg/m^3. A finger's per-joint
limits (``q_min``, ``q_max``, ``tau_max``, ``v_max``, ``a_max``) give one value per joint
coordinate: per joint, or per independent coordinate of a coupled finger (``source``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List, Optional

from pipeline.schema import spec

POSITIVE = {"gt": 0.0}
#: a joint axis: three numbers, not all zero
AXIS = {"length": 3, "numbers": True, "nonzero": True}
TIP_SURFACES = ("hemisphere", "sphere")


@dataclass
class FingerConfig:
    base_pos: List[float] = spec(length=3)
    axes: List[List[float]] = spec(min_items=1, items=AXIS)
    lengths: List[float] = spec(min_items=1, items={"ge": 0.0})
    name: Optional[str] = None
    #: the finger's x axis (where it points at zero angles) and its z axis, palm frame
    base_x: Optional[List[float]] = spec(None, length=3, nonzero=True)
    base_z: Optional[List[float]] = spec(None, length=3, nonzero=True)
    base_quat: Optional[List[float]] = spec(None, length=4, unit_quat=True)
    base_rpy_deg: Optional[List[float]] = spec(None, length=3)
    #: joint coupling: the coordinate each joint follows, and its ratio
    source: Optional[List[int]] = spec(None, items={"ge": 0})
    ratio: Optional[List[float]] = None
    limits_deg: bool = False
    q_min: Optional[List[float]] = None
    q_max: Optional[List[float]] = None
    tau_max: Optional[List[float]] = spec(None, items=POSITIVE)
    #: joint speed (rad/s) and acceleration (rad/s^2) limits per coordinate
    v_max: Optional[List[float]] = spec(None, items=POSITIVE)
    a_max: Optional[List[float]] = spec(None, items=POSITIVE)
    link_radius: Optional[float] = spec(None, gt=0.0)
    tip_radius: Optional[float] = spec(None, gt=0.0)
    #: the fingertip's usable surface
    tip_surface: Optional[str] = spec(None, choices=TIP_SURFACES)


@dataclass
class DHTable:
    theta_offset_deg: List[float] = spec(length=5)
    alpha_deg: List[float] = spec(length=5)
    q_min_deg: List[float] = spec(length=5)
    q_max_deg: List[float] = spec(length=5)


@dataclass
class DigitConfig:
    #: segments (metacarpal, proximal, middle, distal) as fractions of the hand length
    segments: List[float] = spec(min_items=3, items={"ge": 0.0})
    #: base (x / hand breadth, y / hand length)
    base: List[float] = spec(length=2)
    #: the digit's base frame in the palm frame (roll, pitch, yaw), before its D-H table
    base_rpy_deg: Optional[List[float]] = spec(None, length=3)


@dataclass
class HandConfig:
    name: str = spec(pattern=r"[A-Za-z0-9_.-]{1,64}")
    kind: str = spec(choices=("designed", "reference", "shared"))
    #: the DAG stage that provides this hand
    stage: str = spec(pattern=r"[A-Za-z0-9_]{1,64}")
    notes: str = ""
    #: a shared hand's design (kind: shared): the folder ``python -m pipeline multitask=...``
    #: wrote it to, with design.json
    design: Optional[str] = None
    density: Optional[float] = spec(None, gt=0.0)
    palm_radius: Optional[float] = spec(None, gt=0.0)
    fingers: Optional[List[FingerConfig]] = None
    #: the human hand of 003: Denavit-Hartenberg digits scaled by length and breadth
    builder: Optional[str] = spec(None, choices=("dh",))
    hand_length: Optional[float] = spec(None, gt=0.0)
    hand_breadth: Optional[float] = spec(None, gt=0.0)
    #: which hand the D-H table describes: the right, or its mirror image, the left
    side: Optional[str] = spec(None, choices=("right", "left"))
    #: every finger's, unless a finger gives its own
    link_radius: Optional[float] = spec(None, gt=0.0)
    tip_radius: Optional[float] = spec(None, gt=0.0)
    tau_max: Optional[float] = spec(None, gt=0.0)
    v_max: Optional[float] = spec(None, gt=0.0)
    a_max: Optional[float] = spec(None, gt=0.0)
    tip_surface: Optional[str] = spec(None, choices=TIP_SURFACES)
    dh: Optional[DHTable] = None
    digits: Optional[Dict[str, DigitConfig]] = None


#: keys every hand takes
COMMON = ("name", "kind", "stage", "notes")
#: hand-wide values that a finger of a hand with explicit fingers may override
FINGER_DEFAULTS = ("link_radius", "tip_radius", "tau_max", "v_max", "a_max", "tip_surface")
#: the keys each kind of hand uses; any other key would change the cache key and nothing else
KEYS = {
    "designed": COMMON,
    "shared": COMMON + ("design",),
    "fingers": COMMON + ("density", "palm_radius", "fingers") + FINGER_DEFAULTS,
    "dh": COMMON + ("builder", "hand_length", "hand_breadth", "side", "density",
                    "palm_radius", "dh", "digits") + FINGER_DEFAULTS,
}
