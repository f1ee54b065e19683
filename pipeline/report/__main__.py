"""``python -m pipeline.report RUN_DIR|MULTIRUN_DIR``: rebuild a run's or a sweep's report;
``python -m pipeline.report --bundle RUN_DIR OUT.zip``: the run folder as one zip that opens
anywhere (:mod:`pipeline.report.bundle`)."""
from __future__ import annotations

import sys
from pathlib import Path
from typing import Sequence

USAGE = ("usage: python -m pipeline.report RUN_DIR|MULTIRUN_DIR, or "
         "python -m pipeline.report --bundle RUN_DIR OUT.zip")


def kind(path: Path) -> str | None:
    """``run`` (it has a manifest), ``sweep`` (numbered job folders) or None."""
    if (path / "manifest.json").is_file() and (path / "config.yaml").is_file():
        return "run"
    if path.is_dir() and any(p.is_dir() and p.name.isdigit() for p in path.iterdir()):
        return "sweep"
    return None


def main(argv: Sequence[str]) -> int:
    if len(argv) == 3 and argv[0] == "--bundle":
        run = Path(argv[1]).expanduser()
        if kind(run) != "run":
            print(f"report: --bundle: {argv[1]}: not a run directory (config.yaml and "
                  "manifest.json)", file=sys.stderr)
            return 2
        from pipeline.report.bundle import main as bundle

        return bundle(run, Path(argv[2]).expanduser())
    if len(argv) != 1 or argv[0].startswith("-"):
        print(USAGE, file=sys.stderr)
        return 2
    path = Path(argv[0]).expanduser()
    what = kind(path) if path.is_dir() else None
    if what is None:
        print(f"report: {argv[0]}: not a run directory (config.yaml and manifest.json) nor a "
              "multirun directory (numbered job folders)", file=sys.stderr)
        return 2
    from pipeline.report import write_run_report, write_sweep_report

    try:
        page = write_run_report(path) if what == "run" else write_sweep_report(path)
    except (OSError, ValueError) as exc:
        print(f"report: {path}: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    print(page)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
