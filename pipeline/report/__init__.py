"""HTML reports: one page per run (``report.html`` in its run directory) and one per sweep
(``report.html`` and ``results.csv`` in the multirun directory)."""
from pipeline.report.run import write_run_report
from pipeline.report.sweep import write_sweep_report

__all__ = ["write_run_report", "write_sweep_report"]
