"""The number a sweep optimises: ``objective=<stage>.<metric>``, one metric a stage writes.

Hydra's optimising sweepers (Optuna, Nevergrad) read the task function's return value as the
objective. It is named by the top-level ``objective`` key, or, when that is unset, by the
DAG's default (``pipeline.objective``), which applies only when the run selects its stage.
The direction is the sweeper's (``hydra.sweeper.direction`` for Optuna, minimise unless
told otherwise); the pipeline only needs it to give a run without a usable value the worst
value in that direction: +inf when minimising, -inf when maximising. A worst value (not NaN)
because the Optuna plugin counts NaN as a failed trial, and a failed trial beyond its
``max_failure_rate`` (default 0) ends the whole sweep, while an infinite value is a completed
trial that the sampler learns to avoid.
"""
from __future__ import annotations

import math
from typing import Any, Sequence

from pipeline.errors import ConfigError
from pipeline.validate import did_you_mean

FORM = "<stage>.<metric>"


def _split(name: str, selected: Sequence[str]) -> tuple[str, str]:
    stage, sep, metric = str(name).partition(".")
    if not sep or not stage or not metric:
        raise ConfigError("objective", f"{FORM}, with stage one of: {', '.join(selected)}",
                          name)
    return stage, metric


def resolve(container: dict, stages: Sequence[str], selected: Sequence[str],
            required: bool = False) -> str | None:
    """The objective's name, checked against the DAG's ``stages`` and the run's
    ``selected`` ones; None when none applies. An objective the user set must name a stage
    the run selects; the DAG's default is dropped when its stage is not selected, unless an
    optimising sweep (``required``) needs it."""
    explicit = container.get("objective")
    default = (container.get("pipeline") or {}).get("objective")
    name = explicit if explicit is not None else default
    allowed = ", ".join(selected)
    if name is None:
        if required:
            raise ConfigError("objective", f"an optimising sweeper needs objective={FORM}, "
                              f"with stage one of: {allowed}")
        return None
    key = "objective" if explicit is not None else "pipeline.objective"
    stage, _ = _split(name, selected)
    if explicit is None and not required and stage not in selected:
        return None  # the DAG's default, for a run that stops before (or has no) its stage
    if stage not in stages:
        raise ConfigError(key, f"unknown stage {stage!r}{did_you_mean(stage, selected)}; "
                          f"allowed: {allowed}", name)
    if stage not in selected:
        raise ConfigError(key, f"stage {stage!r} is not run (see until/stages); allowed: "
                          f"{allowed}", name)
    return str(name)


def maximizing(sweeper: Any) -> bool:
    """Whether the sweeper's config (``hydra.sweeper``) maximises: Optuna's ``direction``
    (one direction; a multi-objective study is not what one objective feeds), Nevergrad's
    ``optim.maximize``."""
    if sweeper is None:
        return False
    direction = sweeper.get("direction") if hasattr(sweeper, "get") else None
    if direction is not None:
        if not isinstance(direction, str) and hasattr(direction, "__len__") \
                and not hasattr(direction, "name"):
            direction = direction[0] if len(direction) else None
        name = getattr(direction, "name", direction)
        return str(name).lower().startswith("max")
    optim = sweeper.get("optim") if hasattr(sweeper, "get") else None
    return bool(optim.get("maximize", False)) if optim is not None else False


def value(metrics: dict[str, dict], states: dict[str, str], name: str | None,
          maximize: bool = False) -> tuple[float, str]:
    """The objective's value from the run's per-stage ``metrics`` and ``states``
    (computed/cached/failed/skipped), and why it is the worst value when it is ("" when the
    metric was read). Booleans count as 0 and 1."""
    worst = -math.inf if maximize else math.inf
    if name is None:
        return math.nan, "no objective"
    stage, metric = name.split(".", 1)
    state = states.get(stage, "not run")
    if state not in ("computed", "cached"):
        return worst, f"stage {stage} {state}"
    got = metrics.get(stage, {}).get(metric)
    if isinstance(got, bool):
        return float(got), ""
    if not isinstance(got, (int, float)):
        numeric = sorted(k for k, v in metrics.get(stage, {}).items()
                         if isinstance(v, (int, float)))
        what = "no metric" if got is None else "a non-numeric metric"
        return worst, (f"{stage} wrote {what} {metric!r}{did_you_mean(metric, numeric)} "
                       f"(its numbers: {', '.join(numeric)})")
    if not math.isfinite(float(got)):
        return worst, f"{name} is {got}"
    return float(got), ""


def line(name: str, val: float, why: str) -> str:
    """The run's objective line."""
    return f"objective {name} = {val:.6g}" + (f" (worst value: {why})" if why else "")
