"""Artifact I/O: arrays as ``.npz`` (never pickled), numbers as JSON."""
from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Mapping

import numpy as np


def _plain(value: Any) -> Any:
    """JSON-safe scalars: numpy types to Python, non-finite floats to None-free strings."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.tolist()]
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    return value


def _named(exc: OSError, path: Path) -> OSError:
    """The error with the file it was writing (a full disk raises from write() without one)."""
    if exc.filename is None:
        return type(exc)(exc.errno, exc.strerror, str(path))
    return exc


def write_json(path: Path, data: Mapping[str, Any]) -> None:
    text = json.dumps(_plain(data), indent=2, sort_keys=True) + "\n"
    try:
        Path(path).write_text(text)
    except OSError as exc:
        raise _named(exc, path) from None


def read_json(path: Path) -> dict[str, Any]:
    return json.loads(Path(path).read_text())


def save_arrays(path: Path, arrays: Mapping[str, Any]) -> None:
    clean = {}
    for name, arr in arrays.items():
        a = np.asarray(arr)
        if a.dtype == object:
            raise TypeError(f"array {name!r} has dtype object; artifacts hold numbers only")
        clean[name] = a
    try:
        np.savez_compressed(path, **clean)
    except OSError as exc:
        raise _named(exc, path) from None


def load_arrays(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}
