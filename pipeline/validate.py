"""Validation beyond what composition checks, driven by dataclass schemas.

:func:`check_node` walks a plain container against a dataclass: every key must be a field
(a misspelt key is named with the closest field), every value must have the field's type, and
the checks declared as field metadata (see :mod:`pipeline.schema`) must hold. The engine
applies it to its own schema (:class:`pipeline.schema.Config`); the stages apply it to the
nodes they own (``stage``, ``profile``, ``hand``) through the DAG's validators. The first
violation raises :class:`~pipeline.errors.ConfigError` naming the dotted key and what is
allowed. Geometric checks (contacts on the surface) belong to the science.
"""
from __future__ import annotations

import dataclasses
import difflib
import math
import re
import typing
from typing import Any, Iterable, Optional

from omegaconf import DictConfig, OmegaConf

from pipeline.errors import ConfigError
from pipeline import schema
from pipeline.paths import MESH_DIR, resolve_file


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def did_you_mean(name: str, options: Iterable[str]) -> str:
    """``; did you mean 'x'?`` for the closest option, or nothing."""
    close = difflib.get_close_matches(str(name), list(options), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


def unknown_key(key: str, name: str, options: Iterable[str]) -> ConfigError:
    options = sorted(str(o) for o in options)
    hint = did_you_mean(name, options)
    return ConfigError(key, "unknown key" + hint + ("; allowed: " + ", ".join(options)
                                                   if options else ""))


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
    if "word" in meta and not isinstance(value, (list, dict)):
        # a list, or the one word that stands for it
        if value != meta["word"]:
            raise ConfigError(key, meta.get("word_says", f"a list or {meta['word']}"), value)
        return
    if "choices" in meta and value not in meta["choices"]:
        raise ConfigError(key, "allowed: " + ", ".join(map(str, meta["choices"]))
                          + did_you_mean(value, map(str, meta["choices"])), value)
    if "gt" in meta and _is_number(value) and not value > meta["gt"]:
        raise ConfigError(key, f"must be > {meta['gt']}", value)
    if "ge" in meta and _is_number(value) and not value >= meta["ge"]:
        raise ConfigError(key, f"must be >= {meta['ge']}", value)
    if "lt" in meta and _is_number(value) and not value < meta["lt"]:
        raise ConfigError(key, f"must be < {meta['lt']}", value)
    if "le" in meta and _is_number(value) and not value <= meta["le"]:
        raise ConfigError(key, f"must be <= {meta['le']}", value)
    if "pattern" in meta and isinstance(value, str) and not re.fullmatch(meta["pattern"], value):
        raise ConfigError(key, meta.get("pattern_says", f"must match {meta['pattern']}"),
                          value if len(value) <= 80 else value[:77] + "...")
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
    if isinstance(value, dict) and meta.get("values"):
        for k, item in value.items():
            _check_value(f"{key}.{k}", item, meta["values"])
    if meta.get("file") and isinstance(value, str):
        if resolve_file(value) is None:
            says = f"; {meta['file_says']}" if meta.get("file_says") else ""
            raise ConfigError(key, f"file not found (relative to the working directory or to "
                              f"{MESH_DIR}){says}", value)


def _optional(tp: Any) -> tuple[Any, bool]:
    """Optional[X] -> (X, True); anything else -> (tp, False)."""
    if typing.get_origin(tp) is typing.Union:
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1:
            return args[0], True
    return tp, False


_TYPE_NAMES = {float: "a number", int: "an integer", bool: "true or false", str: "a string"}


def _describe(tp: Any) -> str:
    if tp in _TYPE_NAMES:
        return _TYPE_NAMES[tp]
    origin = typing.get_origin(tp)
    if origin in (list, typing.List):
        (inner,) = typing.get_args(tp) or (Any,)
        # "a number" -> "a list of numbers"
        return f"a list of {_TYPE_NAMES[inner].split(' ', 1)[1]}s" if inner in _TYPE_NAMES \
            else "a list"
    if origin in (dict, typing.Dict) or dataclasses.is_dataclass(tp):
        return "a mapping (key: value)"
    return str(tp)


def check_type(key: str, value: Any, tp: Any) -> None:
    """``value`` has the type ``tp`` (dataclasses recursively, with their field checks)."""
    tp, optional = _optional(tp)
    if tp is Any:
        return
    if value is None:
        if optional:
            return
        raise ConfigError(key, f"required: {_describe(tp)}")
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ConfigError(key, f"must be {_describe(tp)}", value)
        check_node(tp, value, key)
        return
    origin = typing.get_origin(tp)
    ok = {float: _is_number, int: lambda v: isinstance(v, int) and not isinstance(v, bool),
          bool: lambda v: isinstance(v, bool), str: lambda v: isinstance(v, str)}.get(tp)
    if ok is not None:
        if not ok(value):
            raise ConfigError(key, f"must be {_describe(tp)}", value)
    elif origin in (list, typing.List):
        if not isinstance(value, list):
            raise ConfigError(key, f"must be {_describe(tp)}", value)
        (inner,) = typing.get_args(tp) or (Any,)
        for i, item in enumerate(value):
            check_type(f"{key}[{i}]", item, inner)
    elif origin in (dict, typing.Dict):
        if not isinstance(value, dict):
            raise ConfigError(key, f"must be {_describe(tp)}", value)
        _, inner = typing.get_args(tp) or (str, Any)
        for k, item in value.items():
            check_type(f"{key}.{k}", item, inner)


def _required(f: dataclasses.Field) -> bool:
    from omegaconf import MISSING

    return (f.default is dataclasses.MISSING or f.default is MISSING) \
        and f.default_factory is dataclasses.MISSING  # type: ignore[misc]


def check_node(cls: type, value: Any, key: str, *, extra_keys: Iterable[str] = ()) -> None:
    """``value`` (a plain dict) against the dataclass ``cls``: no unknown keys, every
    required field present, types, then each field's declared checks."""
    if not isinstance(value, dict):
        raise ConfigError(key or "config", "must be a mapping (key: value)", value)
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    allowed = set(fields) | set(extra_keys)
    for name in value:
        if name not in allowed:
            raise unknown_key(f"{key}.{name}" if key else str(name), str(name), allowed)
    for name, f in fields.items():
        sub = f"{key}.{name}" if key else name
        if name not in value:
            if _required(f):
                raise ConfigError(sub, f"required: {_describe(_optional(hints[name])[0])}")
            continue
        tp = hints[name]
        if "word" in f.metadata and isinstance(value[name], str):
            # the one word that stands for the value (a list's, a node's), or nothing
            _check_value(sub, value[name], dict(f.metadata))
            continue
        if "schema" in f.metadata:
            tp = Optional[f.metadata["schema"]]
        check_type(sub, value[name], tp)
        _check_value(sub, value[name], dict(f.metadata))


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
    check_node(schema.Config, container, "")
    check_requirements(container)
    return container
