"""The sweep report: one row per job (overrides, each stage's state and key metrics, ok),
sortable in the page, the same table as ``results.csv``, and plots comparing the jobs'
key metrics, stage by stage, as PNGs under ``plots/``."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import pandas as pd

from pipeline.artifacts import read_json
from pipeline.report.jobs import JOB_FILE, RUN_LINK
from pipeline.report.render import write_page
from pipeline.report.run import read_config, stage_metrics, summary_names

PLOTS = "plots"


@dataclass
class Job:
    num: int
    overrides: list[str]
    ok: bool
    run_dir: str
    #: the job's run report relative to the sweep directory ("" where there is none)
    report: str = ""
    states: dict[str, str] = field(default_factory=dict)
    #: "<stage>.<metric>" -> value
    metrics: dict[str, Any] = field(default_factory=dict)


def _job_dirs(sweep_dir: Path) -> list[Path]:
    dirs = [p for p in sweep_dir.iterdir() if p.is_dir() and p.name.isdigit()]
    return sorted(dirs, key=lambda p: int(p.name))


def read_job(sweep_dir: Path, job_dir: Path) -> Job:
    """A job from its record and its run's; a job without a record (its worker died, or it
    stopped before its run began) is a row that says so."""
    try:
        rec = read_json(job_dir / JOB_FILE)
    except (OSError, ValueError):
        return Job(int(job_dir.name), [], False, "")
    job = Job(int(rec.get("num", job_dir.name)), [str(o) for o in rec.get("overrides", [])],
              bool(rec.get("ok")), str(rec.get("run_dir", "")))
    run = job_dir / RUN_LINK
    if (run / "report.html").is_file():
        job.report = f"{job_dir.name}/{RUN_LINK}/report.html"
    try:
        manifest = read_json(run / "manifest.json")
        config, _ = read_config(run)
    except (OSError, ValueError):
        return job
    for name in manifest.get("selected") or []:
        rec = (manifest.get("stages") or {}).get(name)
        job.states[name] = str(rec.get("state")) if rec else "not run"
        metrics = stage_metrics(run, name, rec) if rec else {}
        for k in summary_names(config, name):
            if k in metrics:
                job.metrics[f"{name}.{k}"] = metrics[k]
    return job


def _columns(jobs: list[Job]) -> tuple[list[str], list[str]]:
    """Stage names and metric columns in first-seen order."""
    stages: dict[str, None] = {}
    metrics: dict[str, None] = {}
    for j in jobs:
        stages.update(dict.fromkeys(j.states))
        metrics.update(dict.fromkeys(j.metrics))
    return list(stages), list(metrics)


def table(jobs: list[Job]) -> "pd.DataFrame":
    """The results as a DataFrame, one row per job."""
    import pandas as pd

    stages, metrics = _columns(jobs)
    rows = []
    for j in jobs:
        row: dict[str, Any] = {"job": j.num, "overrides": " ".join(j.overrides), "ok": j.ok}
        row.update({f"{s}.state": j.states.get(s, "") for s in stages})
        row.update({m: j.metrics.get(m) for m in metrics})
        row["run_dir"] = j.run_dir
        rows.append(row)
    return pd.DataFrame(rows, columns=["job", "overrides", "ok",
                                       *[f"{s}.state" for s in stages], *metrics, "run_dir"])


def shared_overrides(jobs: list[Job]) -> list[str]:
    """The overrides every job has (the sweep's fixed settings), in the first job's order."""
    recorded = [j for j in jobs if j.overrides]
    if not recorded:
        return []
    common = set(recorded[0].overrides).intersection(*(j.overrides for j in recorded[1:]))
    return [o for o in recorded[0].overrides if o in common] if len(recorded) > 1 else []


def _numeric(v: Any) -> float | None:
    if isinstance(v, bool):
        return float(v)
    if isinstance(v, (int, float)) and math.isfinite(float(v)):
        return float(v)
    return None


def plot(jobs: list[Job], out: Path) -> list[str]:
    """One PNG per stage: a bar per job for each of its key metrics; returns the names."""
    import matplotlib

    matplotlib.use("Agg")  # no display: files only
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    stages, metrics = _columns(jobs)
    shared = shared_overrides(jobs)
    labels = [f"#{j.num} " + " ".join(o.split("=", 1)[-1] for o in j.overrides
                                      if o not in shared) for j in jobs]
    names = []
    for stage in stages:
        cols = [m for m in metrics if m.startswith(stage + ".")
                and any(_numeric(j.metrics.get(m)) is not None for j in jobs)]
        if not cols:
            continue
        ncol = min(3, len(cols))
        nrow = math.ceil(len(cols) / ncol)
        fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 2.8 * nrow + 0.8),
                                 squeeze=False)
        for ax, col in zip(axes.flat, cols):
            vals = [_numeric(j.metrics.get(col)) for j in jobs]
            ax.bar(range(len(jobs)), [math.nan if v is None else v for v in vals],
                   color=["#4c72b0" if j.ok else "#c44e52" for j in jobs])
            ax.set_title(col.split(".", 1)[1], fontsize=9)
            ax.set_xticks(range(len(jobs)), labels, rotation=30, ha="right", fontsize=7)
            ax.tick_params(axis="y", labelsize=7)
        for ax in list(axes.flat)[len(cols):]:
            ax.set_visible(False)
        fig.suptitle(f"{stage} (red: job not ok)", fontsize=10)
        fig.tight_layout()
        name = f"{stage}.png"
        fig.savefig(out / name, dpi=90)
        plt.close(fig)
        names.append(name)
    return names


def write_sweep_report(sweep_dir: Path) -> Path:
    """``report.html``, ``results.csv`` and ``plots/`` in ``sweep_dir``."""
    sweep_dir = Path(sweep_dir)
    if not sweep_dir.is_dir():
        raise NotADirectoryError(str(sweep_dir))
    jobs = [read_job(sweep_dir, d) for d in _job_dirs(sweep_dir)]
    df = table(jobs)
    df.to_csv(sweep_dir / "results.csv", index=False)
    plots = [f"{PLOTS}/{n}" for n in plot(jobs, sweep_dir / PLOTS)]
    stages, metrics = _columns(jobs)
    return write_page(sweep_dir / "report.html", "sweep.html.j2",
                      title=f"Sweep — {sweep_dir.name}", sweep_dir=str(sweep_dir),
                      jobs=jobs, stages=stages, metrics=metrics, plots=plots,
                      shared=shared_overrides(jobs),
                      ok=sum(j.ok for j in jobs))
