"""Figures against their bars: the rows of a stage's validity checks, judged from its metrics.

The table of bars comes from the DAG config's ``pipeline.bars`` (a callable inside the
allowed packages, as a stage's ``_target_``), so the engine knows no stage's bars itself."""
from __future__ import annotations

import math
import operator
from dataclasses import dataclass
from typing import Any, Callable

from pipeline.dag import load_target

OPS: dict[str, Callable[[float, float], bool]] = {
    "<=": operator.le, ">=": operator.ge, "==": operator.eq, "<": operator.lt,
    ">": operator.gt}


@dataclass
class Check:
    check: str
    figure: str
    op: str
    value: Any
    bar: Any
    #: figure against bar: True, False, or None where either is missing
    passed: bool | None
    #: the stage's own boolean for ``check`` (None: the stage has no such metric)
    verdict: bool | None
    #: information rather than a bar the stage must hold (a row marked ``info``): outside it
    #: is shown as such, not as a failure
    info: bool = False


def _number(x: Any) -> float | None:
    if isinstance(x, bool):
        return float(x)
    if isinstance(x, (int, float)):
        return float(x)
    if isinstance(x, str):  # non-finite floats are stored as strings (artifacts._plain)
        try:
            return float(x)
        except ValueError:
            return None
    return None


def load_bars(config: dict) -> dict[str, list[dict]]:
    """The table ``pipeline.bars`` names, for this config; {} where none is named."""
    name = (config.get("pipeline") or {}).get("bars")
    if not name:
        return {}
    return dict(load_target(name, "pipeline.bars")(config) or {})


def load_summary(config: dict, run_dir: Any, manifest: dict) -> dict[str, Any]:
    """What ``pipeline.summary`` says of the run; {} where none is named."""
    name = (config.get("pipeline") or {}).get("summary")
    if not name:
        return {}
    return dict(load_target(name, "pipeline.summary")(run_dir, manifest) or {})


def judge(rows: list[dict], metrics: dict[str, Any]) -> list[Check]:
    """Each row whose figure the stage reported, judged; rows of figures it did not report
    are left out (a stage reports only what applies to its task)."""
    out = []
    for row in rows:
        fig = str(row["figure"])
        if fig not in metrics:
            continue
        bar = row["bar"]
        bar_value = metrics.get(bar) if isinstance(bar, str) else bar
        a, b = _number(metrics[fig]), _number(bar_value)
        op = OPS.get(str(row.get("op", "<=")))
        passed = None if a is None or b is None or op is None or math.isnan(a) else op(a, b)
        verdict = metrics.get(row["check"])
        out.append(Check(str(row["check"]), fig, str(row.get("op", "<=")), metrics[fig],
                         bar_value if bar_value is not None else bar, passed,
                         verdict if isinstance(verdict, bool) else None,
                         bool(row.get("info", False))))
    return out


def flags(metrics: dict[str, Any]) -> dict[str, bool]:
    """The stage's boolean metrics (its verdicts: valid_*, converged, success, ...)."""
    return {k: v for k, v in sorted(metrics.items()) if isinstance(v, bool)}
