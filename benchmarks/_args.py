"""The command line shared by the per-task benchmarks: tasks=a,b profile=NAME overrides..."""
from __future__ import annotations

import sys
from pathlib import Path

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
