"""A multirun job's folder (``<sweep dir>/<num>/``) points at its run: a symlink ``run`` to the
run directory and ``job.json`` (num, overrides, run_dir, ok). Written by the job's own
process, so it works the same on a Dask worker as in the submitting process."""
from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any, Sequence

from pipeline.artifacts import write_json

JOB_FILE = "job.json"
RUN_LINK = "run"


def record_job(job_dir: Path, num: int, overrides: Sequence[str], run_dir: Path,
               ok: bool) -> None:
    job_dir = Path(job_dir)
    job_dir.mkdir(parents=True, exist_ok=True)
    link = job_dir / RUN_LINK
    if link.is_symlink() or link.exists():  # a job Dask ran again after a lost worker
        link.unlink()
    os.symlink(os.path.relpath(Path(run_dir).resolve(), link.parent.resolve()), link,
               target_is_directory=True)
    write_json(job_dir / JOB_FILE, {"num": int(num), "overrides": list(overrides),
                                    "run_dir": str(Path(run_dir).resolve()), "ok": bool(ok)})


def record_hydra_job(result: Any) -> None:
    """The running Hydra job's record for ``result`` (a RunResult); a record that cannot be
    written costs one line on stderr, never the job."""
    try:
        from hydra.core.hydra_config import HydraConfig

        hc = HydraConfig.get()
        record_job(Path(str(hc.runtime.output_dir)), int(hc.job.num),
                   [str(o) for o in hc.overrides.task], result.run_dir, result.ok)
    except Exception as exc:
        print(f"report: job record not written ({type(exc).__name__}: {exc})",
              file=sys.stderr, flush=True)
