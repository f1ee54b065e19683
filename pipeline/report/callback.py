"""The Hydra callback that writes the sweep report when a multirun ends (chosen in the
project's config.yaml as ``hydra/callbacks: report``). Hydra skips ``on_multirun_end`` when a
job failed, which is when the page matters most, so the report is also written at exit if the
multirun did not end normally."""
from __future__ import annotations

import atexit
import sys
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig


class SweepReport(Callback):
    def __init__(self) -> None:
        self.sweep_dir: Path | None = None

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        self.sweep_dir = Path(str(config.hydra.sweep.dir)).resolve()
        # the libraries the page needs load now: at exit, nothing may register exit handlers
        import pipeline.report.sweep  # noqa: F401

        atexit.register(self._write)

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        self.sweep_dir = Path(str(config.hydra.sweep.dir)).resolve()
        self._write()

    def _write(self) -> None:
        sweep_dir, self.sweep_dir = self.sweep_dir, None  # once: at the end or at exit
        if sweep_dir is None or not sweep_dir.is_dir():
            return
        try:
            from pipeline.report.sweep import write_sweep_report

            page = write_sweep_report(sweep_dir)
            print(f"sweep report: {page}", flush=True)
        except Exception as exc:
            print(f"report: {sweep_dir / 'report.html'} not written "
                  f"({type(exc).__name__}: {exc})", file=sys.stderr, flush=True)
