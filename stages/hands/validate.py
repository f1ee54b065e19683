"""Checks of the ``hand`` config node before any computation (named in the DAG's
validators): every field against its schema, a reference hand must build and have a finger
for every hand contact of the task."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional

from omegaconf import DictConfig, OmegaConf

from pipeline.errors import ConfigError
from pipeline.schema import spec
from pipeline.validate import check_node

POSITIVE = {"gt": 0.0}


@dataclass
class FingerConfig:
    base_pos: List[float] = spec(length=3)
    axes: List[List[float]] = spec(min_items=1)
    lengths: List[float] = spec(min_items=1, items={"ge": 0.0})
    name: Optional[str] = None
    #: the finger's x axis (where it points at zero angles) and its z axis, palm frame
    base_x: Optional[List[float]] = spec(None, length=3, nonzero=True)
    base_z: Optional[List[float]] = spec(None, length=3, nonzero=True)
    base_quat: Optional[List[float]] = spec(None, length=4, unit_quat=True)
    base_rpy_deg: Optional[List[float]] = spec(None, length=3)
    #: joint coupling: the coordinate each joint follows, and its ratio
    source: Optional[List[int]] = None
    ratio: Optional[List[float]] = None
    limits_deg: bool = False
    q_min: Optional[List[float]] = None
    q_max: Optional[List[float]] = None
    tau_max: Optional[List[float]] = spec(None, items=POSITIVE)
    #: joint speed (rad/s) and acceleration (rad/s^2) limits per coordinate
    v_max: Optional[List[float]] = spec(None, items=POSITIVE)
    a_max: Optional[List[float]] = spec(None, items=POSITIVE)
    link_radius: float = spec(0.008, gt=0.0)
    tip_radius: float = spec(0.01, gt=0.0)
    #: the fingertip's usable surface
    tip_surface: Optional[str] = spec(None, choices=("hemisphere", "sphere"))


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


@dataclass
class HandConfig:
    name: str = spec(pattern=r"[A-Za-z0-9_.-]{1,64}")
    kind: str = spec(choices=("designed", "reference"))
    #: the DAG stage that provides this hand
    stage: str = spec(pattern=r"[A-Za-z0-9_]{1,64}")
    notes: str = ""
    density: Optional[float] = spec(None, gt=0.0)
    palm_radius: Optional[float] = spec(None, gt=0.0)
    fingers: Optional[List[FingerConfig]] = None
    #: the human hand of 003: Denavit-Hartenberg digits scaled by length and breadth
    builder: Optional[str] = spec(None, choices=("dh",))
    hand_length: Optional[float] = spec(None, gt=0.0)
    hand_breadth: Optional[float] = spec(None, gt=0.0)
    link_radius: Optional[float] = spec(None, gt=0.0)
    tip_radius: Optional[float] = spec(None, gt=0.0)
    tau_max: Optional[float] = spec(None, gt=0.0)
    v_max: Optional[float] = spec(None, gt=0.0)
    a_max: Optional[float] = spec(None, gt=0.0)
    tip_surface: Optional[str] = spec(None, choices=("hemisphere", "sphere"))
    dh: Optional[DHTable] = None
    digits: Optional[Dict[str, DigitConfig]] = None


def check_hand(cfg: DictConfig) -> None:
    hand = OmegaConf.to_container(cfg.hand, resolve=True) if cfg.get("hand") else {}
    kind = hand.get("kind", "designed")
    if kind not in ("designed", "reference"):
        raise ConfigError("hand.kind", "allowed: designed, reference", kind)
    check_node(HandConfig, hand, "hand")
    if kind != "reference":
        return
    if hand.get("builder") == "dh":
        for name in ("hand_length", "hand_breadth", "dh", "digits"):
            if hand.get(name) is None:
                raise ConfigError(f"hand.{name}", "required for a D-H hand (builder: dh)")
    elif hand.get("fingers") is None:
        raise ConfigError("hand.fingers", "required for a reference hand (a list of fingers)")
    for i, f in enumerate(hand.get("fingers") or []):
        k = len(f["axes"])
        if len(f["lengths"]) != k:
            raise ConfigError(f"hand.fingers[{i}].lengths", f"one length per joint ({k})",
                              f["lengths"])
        for name in ("v_max", "a_max", "tau_max"):
            v = f.get(name)
            if v is not None and len(v) != _coordinates(f):
                raise ConfigError(f"hand.fingers[{i}].{name}",
                                  f"one value per coordinate ({_coordinates(f)})", v)
        for name in ("q_min", "q_max"):  # per joint, or per coordinate of a coupled finger
            v = f.get(name)
            if v is not None and len(v) not in (k, _coordinates(f)):
                raise ConfigError(f"hand.fingers[{i}].{name}",
                                  f"one value per joint ({k}) or per coordinate "
                                  f"({_coordinates(f)})", v)
        if f.get("q_min") is not None and f.get("q_max") is not None:
            for j, (lo, hi) in enumerate(zip(f["q_min"], f["q_max"])):
                if not lo < hi:
                    raise ConfigError(f"hand.fingers[{i}].q_max[{j}]",
                                      f"must be > q_min[{j}] ({lo})", hi)
    from stages.hands.reference import load

    try:
        built = load(hand)
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError("hand", f"the reference hand does not build: {exc}",
                          hand.get("name")) from None
    contacts = len(OmegaConf.to_container(cfg.task, resolve=True).get("contacts") or [])
    if len(built.fingers) < contacts:
        raise ConfigError("hand.fingers", f"the task has {contacts} hand contacts and each "
                          f"needs a finger of its own; the hand has {len(built.fingers)}")


def _coordinates(f: Dict[str, Any]) -> int:
    """Independent joint coordinates of a coupled finger (``source`` names them)."""
    src = f.get("source")
    return len(set(src)) if src else len(f["axes"])
