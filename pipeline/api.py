"""The pipeline from Python: ``run(["task=egg_rotate", "profile=ci"])`` composes, checks and
runs exactly what ``python -m pipeline task=egg_rotate profile=ci`` would, and returns the run
with its stages' metrics and arrays. It works in a notebook, in a script and inside a Hydra
app of one's own (the project's configs are composed in a Hydra context of their own).

    from pipeline import api
    run = api.run(["task=sphere_translate", "profile=ci", "until=floating"])
    run.ok, run.path
    run.stages["floating"].metrics["friction_ratio_max"]
    run.arrays("floating")["object_pos"]

Bad input raises :class:`pipeline.errors.ConfigError` (its ``line()`` is the command line's
one-line message) before anything is written; a failed stage is in the result
(``run.ok`` false, ``run.stages[name].reason``), not an exception.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from omegaconf import DictConfig

from pipeline.artifacts import load_arrays, read_json
from pipeline.errors import ConfigError

__all__ = ["ConfigError", "Run", "StageResult", "run", "load"]


@dataclass(frozen=True)
class StageResult:
    """One stage of a run: its state (computed, cached, failed, skipped), its status (ok,
    short, ...), its seconds, its metrics and the folder of its files."""

    name: str
    state: str
    status: str
    seconds: float
    metrics: dict[str, Any]
    path: Path | None
    reason: str = ""

    @property
    def ok(self) -> bool:
        return self.state in ("computed", "cached")

    def arrays(self) -> dict[str, np.ndarray]:
        """The stage's ``artifact.npz``, loaded (an empty dict for a stage without one)."""
        if self.path is None or not (self.path / "artifact.npz").is_file():
            return {}
        return load_arrays(self.path / "artifact.npz")

    def files(self) -> list[Path]:
        """The stage's files (figures, hand models, MCAP replays, JSON)."""
        if self.path is None or not self.path.is_dir():
            return []
        return sorted(p for p in self.path.iterdir() if p.is_file())


@dataclass(frozen=True)
class Run:
    """A finished run: its directory, its stages in DAG order, and the composed config."""

    path: Path
    stages: dict[str, StageResult]
    config: DictConfig | None = field(default=None, repr=False)

    @property
    def ok(self) -> bool:
        return bool(self.stages) and all(s.ok for s in self.stages.values())

    def arrays(self, stage: str) -> dict[str, np.ndarray]:
        return self._stage(stage).arrays()

    def metrics(self, stage: str) -> dict[str, Any]:
        return self._stage(stage).metrics

    def _stage(self, stage: str) -> StageResult:
        if stage not in self.stages:
            raise KeyError(f"{stage!r}: not a stage of this run (its stages: "
                           f"{', '.join(self.stages) or 'none'})")
        return self.stages[stage]


def run(overrides: Sequence[str] = (), quiet: bool = True) -> Run:
    """Compose the project's config with ``overrides`` (as on the command line), check it,
    run the DAG (cached stages are loaded, not computed) and return the run.

    ``quiet`` keeps the stage lines and progress off the terminal; they are logging records
    of the ``pipeline`` and ``stages`` loggers either way, shown by a handler of one's own."""
    from contextlib import nullcontext

    from pipeline import logs
    from pipeline.compose import compose_config, explain
    from pipeline.runner import prepare, run_pipeline

    overrides = [str(o) for o in overrides]
    try:
        cfg = compose_config(overrides)
        prepared = prepare(cfg)
    except ConfigError:
        raise
    except Exception as exc:  # Hydra's, OmegaConf's or YAML's: the same one line as the CLI
        raise ConfigError.from_line(explain(exc, overrides)) from exc
    with nullcontext() if quiet else logs.shown():
        result = run_pipeline(cfg, prepared)
    stages = {n: StageResult(n, r.state, r.status, r.seconds, dict(r.metrics),
                             Path(r.path) if r.path else None, r.reason)
              for n, r in result.records.items()}
    return Run(Path(result.run_dir), stages, cfg)


def load(run_dir: str | Path) -> Run:
    """A run written earlier (its ``manifest.json``), e.g. one of a sweep's."""
    path = Path(run_dir).expanduser().resolve()
    try:
        manifest = read_json(path / "manifest.json")
    except (OSError, ValueError) as exc:
        raise ConfigError("run_dir", f"not a run directory ({exc})", str(run_dir)) from None
    stages = {}
    for name, rec in manifest.get("stages", {}).items():
        where = Path(rec["path"]) if rec.get("path") else None
        metrics: dict[str, Any] = {}
        if where is not None and (where / "metrics.json").is_file():
            metrics = read_json(where / "metrics.json")
        stages[name] = StageResult(name, rec.get("state", ""), rec.get("status", ""),
                                   float(rec.get("seconds", 0.0)), metrics, where,
                                   rec.get("reason", ""))
    return Run(path, stages)
