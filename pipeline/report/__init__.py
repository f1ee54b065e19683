"""HTML reports: one page per run (``report.html`` in its run directory) and one per sweep
(``report.html`` and ``results.csv`` in the multirun directory). The builders are imported on
first use: every run records its job through :mod:`pipeline.report.jobs`, and should not pay
for pandas and matplotlib, which only the sweep page needs."""
from typing import Any

__all__ = ["write_run_report", "write_sweep_report"]


def __getattr__(name: str) -> Any:
    if name == "write_run_report":
        from pipeline.report.run import write_run_report

        return write_run_report
    if name == "write_sweep_report":
        from pipeline.report.sweep import write_sweep_report

        return write_sweep_report
    raise AttributeError(f"module 'pipeline.report' has no attribute {name!r}")
