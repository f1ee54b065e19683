"""Validation beyond types, driven by the metadata declared in :mod:`pipeline.schema`.

The first violation raises :class:`~pipeline.errors.ConfigError` naming the dotted key and
what is allowed. Geometric checks (contacts on the surface) belong to the science and are run
by the validators that the DAG config names.
"""
from __future__ import annotations

import dataclasses
import math
import typing
from typing import Any

from omegaconf import DictConfig, OmegaConf

from pipeline.errors import ConfigError
from pipeline import schema
from pipeline.paths import resolve_file


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def check_finite(node: Any, key: str = "") -> None:
    """Every number anywhere in the config is finite (catches NaN/inf overrides)."""
    if isinstance(node, dict):
        for k, v in node.items():
            check_finite(v, f"{key}.{k}" if key else str(k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            check_finite(v, f"{key}[{i}]")
    elif isinstance(node, float) and not math.isfinite(node):
        raise ConfigError(key, "must be a finite number", node)


def _check_value(key: str, value: Any, meta: dict) -> None:
    if value is None:
        return
    if "choices" in meta and value not in meta["choices"]:
        raise ConfigError(key, "allowed: " + ", ".join(meta["choices"]), value)
    if "gt" in meta and _is_number(value) and not value > meta["gt"]:
        raise ConfigError(key, f"must be > {meta['gt']}", value)
    if "ge" in meta and _is_number(value) and not value >= meta["ge"]:
        raise ConfigError(key, f"must be >= {meta['ge']}", value)
    if meta.get("numbers") and not (isinstance(value, list)
                                    and all(_is_number(v) for v in value)):
        raise ConfigError(key, "must be a list of numbers", value)
    if isinstance(value, list):
        if "length" in meta and len(value) != meta["length"]:
            raise ConfigError(key, f"must be a list of {meta['length']} numbers", value)
        if "min_items" in meta and len(value) < meta["min_items"]:
            raise ConfigError(key, f"needs at least {meta['min_items']} item(s)", value)
        if meta.get("nonzero") and all(_is_number(v) for v in value):
            if math.sqrt(sum(v * v for v in value)) < 1e-12:
                raise ConfigError(key, "must be a nonzero vector", value)
        if meta.get("unit_quat"):
            norm = math.sqrt(sum(v * v for v in value))
            if abs(norm - 1.0) > 1e-3:
                raise ConfigError(
                    key, f"must be a unit quaternion (x, y, z, w), |q| = {norm:.6g}", value)
        item_meta = meta.get("items")
        if item_meta:
            for i, item in enumerate(value):
                _check_value(f"{key}[{i}]", item, item_meta)
    if meta.get("file") and isinstance(value, str):
        if resolve_file(value) is None:
            raise ConfigError(key, "file not found (relative to the working directory or "
                              "conf/object/meshes)", value)


def _unwrap(tp: Any) -> Any:
    """Optional[X] -> X; List[X] stays."""
    if typing.get_origin(tp) is typing.Union:
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return args[0] if len(args) == 1 else tp
    return tp


def check_dataclass(cls: type, value: Any, key: str) -> None:
    """Apply field metadata of ``cls`` to the plain-container ``value`` recursively."""
    if value is None or not isinstance(value, dict):
        return
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        sub = f"{key}.{f.name}" if key else f.name
        v = value.get(f.name)
        _check_value(sub, v, dict(f.metadata))
        tp = _unwrap(hints[f.name])
        if dataclasses.is_dataclass(tp):
            check_dataclass(tp, v, sub)
        elif typing.get_origin(tp) in (list, typing.List):
            (inner,) = typing.get_args(tp) or (None,)
            if dataclasses.is_dataclass(inner) and isinstance(v, list):
                for i, item in enumerate(v):
                    check_dataclass(inner, item, f"{sub}[{i}]")


def check_requirements(container: dict) -> None:
    """Fields that a segment type or a shape needs."""
    for i, seg in enumerate(container["task"].get("motion") or []):
        for name in schema.SEGMENT_REQUIRED.get(seg["type"], ()):
            if seg.get(name) is None:
                raise ConfigError(f"task.motion[{i}].{name}",
                                  f"required for a '{seg['type']}' segment")
        if seg["type"] == "ee_path" and container["task"].get("ce_point") is None:
            raise ConfigError("task.ce_point", "required by an ee_path segment "
                              "(the object point that follows the path, object frame)")
    obj = container["object"]
    for name in schema.SHAPE_REQUIRED.get(obj["shape"], ()):
        if obj.get(name) is None:
            raise ConfigError(f"object.{name}", f"required for shape '{obj['shape']}'")
    inertia = obj.get("inertia")
    if inertia is not None and len(inertia) not in (3, 9):
        raise ConfigError("object.inertia", "3 principal moments or 9 entries (3x3)", inertia)
    start = container["task"]["start"]
    if start.get("quat") is not None and start.get("rpy_deg") is not None:
        raise ConfigError("task.start", "give either quat or rpy_deg, not both")


def validate(cfg: DictConfig) -> dict:
    """Run every engine-level check; returns the resolved plain container."""
    try:
        container = OmegaConf.to_container(cfg, resolve=True, throw_on_missing=True)
    except Exception as exc:  # missing mandatory value, bad interpolation
        key = getattr(exc, "full_key", None) or "config"
        raise ConfigError(str(key), str(getattr(exc, "msg", exc)).splitlines()[0]) from None
    assert isinstance(container, dict)
    check_finite(container)
    check_dataclass(schema.Config, container, "")
    check_requirements(container)
    return container


