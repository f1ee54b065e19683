"""Checks of the ``hand`` config node before any computation (named in the DAG's
validators): every field against its schema (:mod:`stages.lib.hands.schema`), only the keys its
kind of hand uses, consistent per-joint lists and joint ranges, and a reference hand must
build and have a finger for every hand contact of the task."""
from __future__ import annotations

import math
from typing import Any, Dict, List

from omegaconf import DictConfig, OmegaConf

from pipeline.errors import ConfigError
from pipeline.validate import check_node, did_you_mean
from stages.lib.hands.schema import FINGER_DEFAULTS, KEYS, HandConfig

#: where a designed hand's values come from instead
DESIGNED_FROM = {name: f"stage.synthesis.{name}" for name in
                 ("tau_max", "v_max", "a_max", "link_radius", "tip_radius", "density")}
DESIGNED_FROM.update(palm_radius="task.base.radius", fingers="stage.synthesis (its design)",
                     tip_surface="stage.synthesis (a hemisphere)")
#: a revolute joint's range, in rad, lies within one turn either way
TURN = 2.0 * math.pi


def _layout(hand: Dict[str, Any]) -> str:
    if hand.get("kind", "designed") in ("designed", "shared"):
        return str(hand.get("kind", "designed"))
    return "dh" if hand.get("builder") == "dh" else "fingers"


def _check_keys(hand: Dict[str, Any]) -> None:
    """A key the hand's kind does not use is refused: it would change the cache key and
    nothing else."""
    layout = _layout(hand)
    allowed = KEYS[layout]
    for name in hand:
        if name in allowed or name not in KEYS["fingers"] + KEYS["dh"]:
            continue  # unknown keys are the schema's to name
        if layout == "designed":
            raise ConfigError(f"hand.{name}", "not used by a designed hand (kind: designed); "
                              f"it comes from {DESIGNED_FROM.get(name, 'the synthesis')}")
        if layout == "shared":
            raise ConfigError(f"hand.{name}", "not used by a shared hand (kind: shared); it "
                              "comes from its design (hand.design)")
        if layout == "dh":
            raise ConfigError(f"hand.{name}", "not used by a D-H hand (builder: dh), which "
                              "builds its fingers from hand.digits and hand.dh")
        raise ConfigError(f"hand.{name}", "not used by a hand with explicit fingers (it "
                          "has no builder: dh)")
    if layout == "fingers":
        fingers = hand.get("fingers") or []
        for name in FINGER_DEFAULTS:
            if hand.get(name) is not None and fingers and all(
                    f.get(name) is not None for f in fingers):
                raise ConfigError(f"hand.{name}", "every finger sets its own; set "
                                  f"hand.fingers.<i>.{name} instead", hand[name])


def _check_provider(cfg: DictConfig, hand: Dict[str, Any]) -> None:
    """``hand.stage`` names a stage the DAG runs for this kind of hand (the stages that need
    the hand name it through ``${hand.stage}``)."""
    stages = OmegaConf.to_container(cfg.pipeline, resolve=True).get("stages") or {}
    raw = OmegaConf.to_container(cfg.pipeline, resolve=False).get("stages") or {}
    enabled = [n for n, s in stages.items() if s.get("enabled", True)]
    if not any("${hand.stage}" in (raw[n].get("needs") or []) for n in enabled):
        return  # a DAG without a hand (floating_grasp)
    name = hand.get("stage")
    if name is not None and name not in enabled:
        raise ConfigError("hand.stage", f"the stage that provides a {hand.get('kind')} hand; "
                          "allowed: " + ", ".join(enabled) + did_you_mean(name, enabled), name)


def _coordinates(f: Dict[str, Any]) -> int:
    """Independent joint coordinates of a coupled finger (``source`` names them)."""
    src = f.get("source")
    return len(set(src)) if src else len(f["axes"])


def _check_ranges(key: str, lo: List[float], hi: List[float], deg: bool, unit: str) -> None:
    for j, (a, b) in enumerate(zip(lo, hi)):
        if not a < b:
            raise ConfigError(f"{key}q_max{unit}[{j}]", f"must be > q_min{unit}[{j}] ({a})", b)
        for name, v in ((f"q_min{unit}", a), (f"q_max{unit}", b)):
            rad = math.radians(v) if deg else v
            if abs(rad) > TURN + 1e-9:
                raise ConfigError(f"{key}{name}[{j}]", "must be within one turn (+-360 deg, "
                                  "+-6.283 rad)" + ("" if deg else "; without limits_deg: "
                                                    "true the limits are in radians"), v)


def _check_finger(i: int, f: Dict[str, Any]) -> None:
    key = f"hand.fingers[{i}]."
    k = len(f["axes"])
    for name in ("lengths", "source", "ratio"):
        v = f.get(name)
        if v is not None and len(v) != k:
            raise ConfigError(key + name, f"one value per joint ({k})", v)
    src = f.get("source")
    if src is not None and sorted(set(src)) != list(range(len(set(src)))):
        raise ConfigError(key + "source", "the joints' coordinates must be numbered "
                          f"0..{len(set(src)) - 1} with none left out", src)
    for j, r in enumerate(f.get("ratio") or []):
        if r == 0:
            raise ConfigError(f"{key}ratio[{j}]", "must be nonzero (a joint turns with its "
                              "coordinate)", r)
    n = _coordinates(f)
    for name in ("q_min", "q_max", "tau_max", "v_max", "a_max"):
        v = f.get(name)
        if v is not None and len(v) != n:
            raise ConfigError(key + name, f"one value per joint coordinate ({n})", v)
    q_min, q_max = f.get("q_min"), f.get("q_max")
    if q_min is not None or q_max is not None:
        deg = bool(f.get("limits_deg"))
        lo = q_min if q_min is not None else [-180.0 if deg else -math.pi] * n
        hi = q_max if q_max is not None else [180.0 if deg else math.pi] * n
        _check_ranges(key, lo, hi, deg, "")


def check_hand(cfg: DictConfig) -> None:
    hand = OmegaConf.to_container(cfg.hand, resolve=True) if cfg.get("hand") else {}
    kind = hand.get("kind", "designed")
    if kind not in ("designed", "reference", "shared"):
        raise ConfigError("hand.kind", "allowed: designed, reference, shared", kind)
    check_node(HandConfig, hand, "hand")
    _check_keys(hand)
    _check_provider(cfg, hand)
    if kind == "shared":
        from pathlib import Path

        if not hand.get("design") or not (Path(str(hand["design"])) / "design.json").is_file():
            raise ConfigError("hand.design", "the folder of a shared hand's design (with "
                              "design.json, as python -m pipeline multitask=... writes it)",
                              hand.get("design"))
    if kind != "designed" and cfg.task.get("base") == "auto":
        # a hand that exists (or one designed for several tasks) is placed by the task: the
        # contacts stage's placement is for the hand it designs
        raise ConfigError("task.base", f"a {kind} hand is placed by the task: give task.base as "
                          "{pos: [x, y, z], rpy_deg: [r, p, y], radius: r}", "auto")
    if kind != "reference":
        return
    if hand.get("builder") == "dh":
        for name in ("hand_length", "hand_breadth", "dh", "digits"):
            if hand.get(name) is None:
                raise ConfigError(f"hand.{name}", "required for a D-H hand (builder: dh)")
        if not hand["digits"]:
            raise ConfigError("hand.digits", "needs at least 1 digit")
        dh = hand["dh"]
        _check_ranges("hand.dh.", dh["q_min_deg"], dh["q_max_deg"], True, "_deg")
    elif hand.get("fingers") is None:
        raise ConfigError("hand.fingers", "required for a reference hand (a list of fingers)")
    for i, f in enumerate(hand.get("fingers") or []):
        _check_finger(i, f)
    from stages.lib.hands.reference import load

    try:
        built = load(hand)
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError("hand", f"the reference hand does not build: {exc}",
                          hand.get("name")) from None
    from stages.lib.tasks.model import hand_contact_count

    contacts = hand_contact_count(OmegaConf.to_container(cfg.task, resolve=True))
    if len(built.fingers) < contacts:
        raise ConfigError("hand.fingers", f"the task has {contacts} hand contacts and each "
                          f"needs a finger of its own; the hand has {len(built.fingers)}")
