"""What the per-task benchmarks share: the command line (tasks=a,b profile=NAME overrides...)
and a quiet in-process pipeline run."""
from __future__ import annotations

import contextlib
import io
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def tasks_profile_overrides(argv: list[str]) -> tuple[list[str], str, list[str]]:
    from pipeline.regress import catalogue

    tasks, profile, extra = catalogue(), "ci", []
    for a in argv:
        if a.startswith("tasks="):
            tasks = [t for t in a[6:].strip("[]").split(",") if t]
        elif a.startswith("profile="):
            profile = a[8:]
        else:
            extra.append(a)
    return tasks, profile, extra


def run_quiet(overrides: list[str]) -> tuple[Any, Any]:
    """Compose the config from ``overrides`` and run the pipeline in this process, its
    per-stage lines swallowed; returns (config, run result)."""
    from pipeline.compose import compose_config
    from pipeline.runner import prepare, run_pipeline

    cfg = compose_config(overrides)
    with contextlib.redirect_stdout(io.StringIO()):
        return cfg, run_pipeline(cfg, prepare(cfg))
