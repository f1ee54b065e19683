"""The vector a refinement searches: settings under ``stage.simulate``, each mapped from
[0, 1] onto its range [low, high], linearly or on a log scale."""
from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np


@dataclass(frozen=True)
class Parameter:
    path: str  # dotted, under stage.simulate
    low: float
    high: float
    log: bool = False

    def value(self, x: float) -> float:
        x = float(np.clip(x, 0.0, 1.0))
        if x in (0.0, 1.0):  # the ends exactly, not through exp(log(.))
            return self.low if x == 0.0 else self.high
        if self.log:
            return float(np.exp(np.log(self.low) + x * (np.log(self.high) - np.log(self.low))))
        return float(self.low + x * (self.high - self.low))

    def unit(self, v: float) -> float:
        """Where the value v lies in [0, 1] (clipped to the range)."""
        if self.log:
            u = (np.log(v) - np.log(self.low)) / (np.log(self.high) - np.log(self.low))
        else:
            u = (v - self.low) / (self.high - self.low)
        return float(np.clip(u, 0.0, 1.0))


class Space:
    def __init__(self, parameters: Sequence[Mapping[str, Any]]) -> None:
        self.parameters = [Parameter(str(p["path"]), float(p["low"]), float(p["high"]),
                                     bool(p.get("log", False))) for p in parameters]

    @property
    def names(self) -> list[str]:
        return [p.path for p in self.parameters]

    def values(self, x: np.ndarray) -> np.ndarray:
        return np.array([p.value(v) for p, v in zip(self.parameters, np.asarray(x, float))])

    def unit(self, params: Mapping[str, Any]) -> np.ndarray:
        """The nominal settings' point in [0, 1]^d."""
        return np.array([p.unit(float(get(params, p.path))) for p in self.parameters])

    def settings(self, params: Mapping[str, Any], x: np.ndarray) -> dict[str, Any]:
        """``params`` (stage.simulate) with the point's values put in."""
        out = copy.deepcopy(dict(params))
        for p, v in zip(self.parameters, self.values(x)):
            put(out, p.path, float(v))
        return out


def get(node: Mapping[str, Any], path: str) -> Any:
    for part in path.split("."):
        node = node[part]
    return node


def put(node: dict[str, Any], path: str, value: Any) -> None:
    *parents, last = path.split(".")
    for part in parents:
        node = node[part]
    node[last] = value
