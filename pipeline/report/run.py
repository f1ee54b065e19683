"""The run report: ``report.html`` in a run directory, built from what the run wrote there
(config.yaml, manifest.json, the stage links), so it can be rebuilt at any time."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from pipeline.artifacts import read_json
from pipeline.report.checks import Check, flags, judge, load_bars, load_summary
from pipeline.report.render import write_page

#: stage files the page links to (models, 3-D scenes, records), besides every PNG it shows
LINKED = ("hand.urdf", "hand.xml", "scene.xml", "morphology.json", "metrics.json",
          "meta.json", "traceback.txt", "runs.json", "refined.yaml", "contacts.json")


@dataclass
class StageView:
    name: str
    state: str
    status: str = ""
    seconds: float = 0.0
    reason: str = ""
    key: str = ""
    #: the stage's folder relative to the run directory ("" where the run has none)
    folder: str = ""
    metrics: dict[str, Any] = field(default_factory=dict)
    key_metrics: dict[str, Any] = field(default_factory=dict)
    checks: list[Check] = field(default_factory=list)
    flags: dict[str, bool] = field(default_factory=dict)
    figures: list[str] = field(default_factory=list)
    files: list[str] = field(default_factory=list)
    #: the run links the stage's entry, which is no longer there (pruned from the cache)
    gone: bool = False


def read_config(run_dir: Path) -> tuple[dict[str, Any], str]:
    text = (run_dir / "config.yaml").read_text()
    return dict(OmegaConf.to_container(OmegaConf.create(text), resolve=False) or {}), text


def _folder(run_dir: Path, name: str, path: str) -> Path | None:
    """The stage's files as the run directory reaches them: its link, or the kept failure."""
    for cand in (run_dir / name, Path(path) if path else None):
        if cand is not None and cand.is_dir():
            return cand
    return None


def _relative(run_dir: Path, folder: Path) -> str:
    if folder == run_dir / folder.name:  # the link: keep it, not the cache path behind it
        return folder.name
    try:
        return folder.resolve().relative_to(run_dir.resolve()).as_posix()
    except ValueError:
        return ""


def summary_names(config: dict[str, Any], stage: str) -> list[str]:
    spec = ((config.get("pipeline") or {}).get("stages") or {}).get(stage) or {}
    return [str(s) for s in spec.get("summary") or ()]


def stage_metrics(run_dir: Path, name: str, rec: dict[str, Any]) -> dict[str, Any]:
    if rec.get("metrics"):
        return dict(rec["metrics"])
    folder = _folder(run_dir, name, str(rec.get("path", "")))
    try:
        return read_json(folder / "metrics.json") if folder else {}
    except (OSError, ValueError):
        return {}


def stage_views(run_dir: Path, config: dict[str, Any], manifest: dict[str, Any],
                bars: dict[str, list[dict]]) -> list[StageView]:
    views = []
    records = manifest.get("stages") or {}
    for name in manifest.get("selected") or list(records):
        rec = records.get(name)
        if rec is None:  # the run ended (or was killed) before this stage
            views.append(StageView(name, "not run"))
            continue
        metrics = stage_metrics(run_dir, name, rec)
        view = StageView(name, str(rec.get("state", "")), str(rec.get("status", "")),
                         float(rec.get("seconds") or 0.0), str(rec.get("reason", "")),
                         str(rec.get("key", "")), metrics=metrics)
        view.key_metrics = {k: metrics[k] for k in summary_names(config, name) if k in metrics}
        view.checks = judge(bars.get(name, []), metrics)
        view.flags = flags(metrics)
        folder = _folder(run_dir, name, str(rec.get("path", "")))
        link = run_dir / name
        view.gone = folder is None and link.is_symlink()
        if folder is not None:
            view.folder = _relative(run_dir, folder)
        if view.folder:
            present = sorted(p.name for p in folder.iterdir() if p.is_file())
            view.figures = [f for f in present if f.endswith(".png")]
            view.files = [f for f in present if f in LINKED or f.endswith(".mcap")]
        views.append(view)
    return views


def write_run_report(run_dir: Path, config: dict[str, Any] | None = None,
                     compiled: Path | None = None) -> Path:
    """``<run_dir>/report.html``; raises OSError/ValueError where the run's record is
    unreadable. ``config``: the run's config as its ``config.yaml`` holds it, from a run
    that has it at hand (read from the file otherwise); ``compiled``: where compiled
    templates are kept (:func:`pipeline.report.render.environment`)."""
    run_dir = Path(run_dir)
    if config is None:
        config, config_text = read_config(run_dir)
    else:
        config_text = (run_dir / "config.yaml").read_text()
    manifest = read_json(run_dir / "manifest.json")
    try:
        bars = load_bars(config)
    except Exception as exc:  # the page still shows the stages' own verdicts
        bars, bars_error = {}, f"{type(exc).__name__}: {exc}"
    else:
        bars_error = ""
    try:
        summary = load_summary(config, run_dir, manifest)
    except Exception as exc:  # the page still shows every stage
        summary = {"error": f"{type(exc).__name__}: {exc}"}
    task = config.get("task") or {}
    stages = stage_views(run_dir, config, manifest, bars)
    return write_page(run_dir / "report.html", "run.html.j2", compiled=compiled,
                      title=f"{task.get('name', 'run')} — {run_dir.name}",
                      task=task, run_dir=str(run_dir), manifest=manifest,
                      config_text=config_text, stages=stages, bars_error=bars_error,
                      summary=summary)
