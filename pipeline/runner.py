"""Run the DAG for one composed config: validate, key, look up or compute, record the run."""
from __future__ import annotations

import errno
import json
import logging
import os
import shutil
import sys
import time
import traceback
import uuid
from contextlib import ExitStack
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable

from omegaconf import DictConfig, OmegaConf

from pipeline import digest, numerics, objective, schema
from pipeline.artifacts import read_json, save_arrays, write_json
from pipeline.cache import MEMO, Cache, Entry
from pipeline.dag import Dag, Stage, check_target, load_target
from pipeline.errors import ConfigError, OutputError, StageFailed
from pipeline.report.run import write_run_report
from pipeline.validate import validate

log = logging.getLogger(__name__)


@dataclass
class StageContext:
    """What a stage callable gets: only the config nodes it declared, its inputs, a directory."""

    name: str
    key: str
    cfg: DictConfig
    inputs: dict[str, Entry]
    out: Path
    progress: bool = False
    #: where a stage may run work on Dask (the ``dask`` node); it never changes a result, so
    #: it is not part of the key
    dask: dict[str, Any] = field(default_factory=dict)
    #: extra fields the stage adds to meta.json (e.g. mass, inertia of the object)
    meta: dict[str, Any] = field(default_factory=dict)

    def save_arrays(self, **arrays: Any) -> None:
        save_arrays(self.out / "artifact.npz", arrays)

    def write_json(self, name: str, data: dict) -> None:
        write_json(self.out / name, data)

    def path(self, name: str) -> Path:
        return self.out / name

    @property
    def logger(self) -> logging.Logger:
        return logging.getLogger(f"stages.{self.name}")

    def log(self, msg: str) -> None:
        self.logger.info(f"  [{self.name}] {msg}")


@dataclass
class StageRecord:
    name: str
    state: str  # computed | cached | failed | skipped
    key: str = ""
    status: str = ""
    seconds: float = 0.0
    path: str = ""
    reason: str = ""
    metrics: dict = field(default_factory=dict)


@dataclass
class RunResult:
    run_dir: Path
    records: dict[str, StageRecord]

    @property
    def ok(self) -> bool:
        return all(r.state in ("computed", "cached") for r in self.records.values())

    def metrics(self) -> dict[str, dict]:
        return {n: r.metrics for n, r in self.records.items()}


def _select_nodes(container: dict, reads: tuple[str, ...]) -> dict:
    """The values of the declared config nodes, as a nested dict (for the stage) and flat."""
    out: dict = {}
    for path in reads:
        node: Any = container
        for part in path.split("."):
            node = node.get(part) if isinstance(node, dict) else None
        cur = out
        parts = path.split(".")
        for part in parts[:-1]:
            cur = cur.setdefault(part, {})
        cur[parts[-1]] = node
    return out


def stage_key(stage: Stage, container: dict, upstream: dict[str, str],
              libraries: tuple[str, ...]) -> tuple[str, dict]:
    inputs = {
        "stage": stage.name,
        "code": digest.code_digest(stage.module),
        "config": {p: _select_nodes(container, (p,)) for p in stage.reads},
        "upstream": upstream,
        "libraries": digest.library_majors(libraries),
        # the kernels the numbers were computed with (pipeline/numerics.py)
        "numerics": numerics.key(),
    }
    files = {k: v for k, v in digest.file_digests(schema.Config, container).items()
             if any(k == p or k.startswith(p + ".") for p in stage.reads)}
    if files:  # only where a read node names a file: every other key stays as it was
        inputs["files"] = files
    return digest.sha256(digest.canonical_json(inputs)), inputs


def _summary(stage: Stage, metrics: dict) -> str:
    parts = []
    for k in stage.summary:
        if k in metrics:
            v = metrics[k]
            parts.append(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}")
    return " ".join(parts)


def _print_line(rec: StageRecord, stage: Stage) -> None:
    extra = rec.reason if rec.state in ("failed", "skipped") else _summary(stage, rec.metrics)
    if rec.status == "short":
        extra = f"{rec.metrics.get('reason', '')}; {extra}"
    log.info(f"{rec.name:<15} {rec.state:<9} {rec.seconds:8.2f} s  {rec.status:<13} {extra}")


def run_validators(cfg: DictConfig, names: list[str]) -> None:
    for i, name in enumerate(names):
        load_target(name, f"pipeline.validators[{i}]")(cfg)


def prepare(cfg: DictConfig) -> tuple[dict, Dag, list[str], set[str]]:
    """Every check that must pass before anything is computed or written."""
    container = validate(cfg)
    # the validators first: a bad group value (hand.kind) is named before the DAG it shapes
    run_validators(cfg, list(container["pipeline"].get("validators") or ()))
    # the run report's bars, the hand comparison's figures, the multi-task design
    for key in ("bars", "summary", "comparison", "shared_design"):
        if container["pipeline"].get(key):
            check_target(container["pipeline"][key], f"pipeline.{key}")
    dag = Dag.from_config(container["pipeline"]["stages"])
    selected = dag.select(container.get("stages") or (), container.get("until"))
    force = dag.check_force(container.get("force") or ())
    objective.resolve(container, list(dag.stages), selected)
    return container, dag, selected, force


def _run_dir(container: dict) -> Path:
    label = "run"
    task = container.get("task")
    if isinstance(task, dict) and task.get("name"):
        label = str(task["name"])
    now = time.time()
    stamp = time.strftime("%Y%m%d-%H%M%S", time.localtime(now)) + f".{int(now * 1e3) % 1000:03d}"
    return (Path(container["paths"]["outputs"]).expanduser().resolve() / "runs"
            / f"{stamp}_{label}_{uuid.uuid4().hex[:6]}")


#: a used stage without an entry, in its user's key
ABSENT = "absent"

#: statuses of a usable result: ``short`` is one below its stage's own quality bar that later
#: stages may still build on (a stage says so only where its config allows it); its
#: ``reason`` is printed on the stage's line
USABLE = ("ok", "short")


def one_blas_thread() -> Any:
    """A context in which BLAS runs on one thread, as it does on a Dask worker
    (``cluster.THREAD_ENV``). A threaded BLAS splits large sums (a dot product of 10^4
    terms and more) across threads and so rounds them differently: without this, a stage
    computed in a plain run on this machine's cores and the same stage computed on a worker
    would store different numbers under the same key, and iterative solves can amplify that
    into a different result. numpy and scipy each load their own BLAS; both are loaded first
    so that both are limited."""
    import numpy  # noqa: F401
    from threadpoolctl import threadpool_limits

    numerics.load_scipy_blas()

    return threadpool_limits(limits=1, user_api="blas")


def _error(ctx: StageContext, exc: BaseException) -> tuple[dict, str]:
    try:
        (ctx.out / "traceback.txt").write_text(traceback.format_exc())
    except OSError:
        pass  # a full disk: the reason still reaches the run's record
    return {"status": "error", "converged": False}, f"{type(exc).__name__}: {exc}"


def _compute(stage: Stage, fn: Callable | None, ctx: StageContext) -> tuple[dict, str | None]:
    """Run the stage (``fn`` None: import its callable first); returns its metrics and None,
    or metrics and the failure reason."""
    try:
        if fn is None:
            fn = stage.load()
        with one_blas_thread():
            metrics = fn(ctx) or {}
    except OSError as exc:  # the stage's own files on a full disk or a read-only cache
        if exc.errno not in (errno.ENOSPC, errno.EROFS, errno.EDQUOT):
            return _error(ctx, exc)
        return {"status": "error", "converged": False}, OutputError.from_os(exc).line()
    except StageFailed as exc:
        metrics = dict(exc.metrics)
        metrics.setdefault("status", "failed")
        metrics.setdefault("converged", False)
        return metrics, exc.reason
    except Exception as exc:  # a bug or a library error: keep the traceback for the user
        return _error(ctx, exc)
    metrics = dict(metrics)
    metrics.setdefault("status", "ok")
    metrics.setdefault("converged", True)
    if metrics["status"] not in USABLE:
        return metrics, str(metrics.get("reason", metrics["status"]))
    return metrics, None


def run_pipeline(cfg: DictConfig, prepared: tuple | None = None) -> RunResult:
    # every entry this run loads or writes stays held until the run ends, so that a prune
    # meanwhile cannot remove an upstream that a later stage still reads
    with ExitStack() as held:
        return _run_pipeline(cfg, prepared, held)


def _inside(path: Path, root: Path, key: str) -> Path:
    """``path`` resolved; a path that would leave ``root`` is bad input naming ``key``."""
    resolved, base = path.resolve(), root.resolve()
    if not resolved.is_relative_to(base):
        raise ConfigError(key, f"resolves to {resolved}, outside {base}")
    return resolved


def _create(path: Path, what: str) -> None:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{path} ({what})", OutputError.from_os(exc).problem) from None


def _run_pipeline(cfg: DictConfig, prepared: tuple | None, held: ExitStack) -> RunResult:
    container, dag, selected, force = prepared or prepare(cfg)
    libraries = tuple(container["cache"]["libraries"])
    outputs = Path(container["paths"]["outputs"]).expanduser().resolve()
    cache = Cache(Path(container["cache"]["dir"]).expanduser().resolve()
                  if container["cache"].get("dir") else outputs / "cache")
    run_dir = _inside(_run_dir(container), outputs / "runs", "task.name")
    for name in selected:  # stage names are folders of the cache
        _inside(cache.root / name, cache.root, f"pipeline.stages.{name}")
    _create(outputs, "paths.outputs")
    _create(cache.root, "cache.dir")
    imports_memo = cache.root / MEMO / "imports.json"
    digest.load_memo(imports_memo)
    try:
        run_dir.mkdir(parents=True)
        (run_dir / "config.yaml").write_text(config_yaml(container))
    except OSError as exc:
        raise OutputError(f"{run_dir} (the run directory)",
                          OutputError.from_os(exc).problem) from None
    progress = bool(container.get("progress", True)) and sys.stdout.isatty()
    records: dict[str, StageRecord] = {}
    keys: dict[str, str] = {}
    entries: dict[str, Entry] = {}
    unwritten: list[dict] = []

    def manifest() -> None:
        """Rewritten after every stage: a run killed midway says ``complete: false``."""
        complete = len(records) == len(selected)
        data = {
            "run_dir": str(run_dir), "cache": str(cache.root), "selected": selected,
            "complete": complete,
            "ok": complete and all(r.state in ("computed", "cached") for r in records.values()),
            "stages": {n: {"key": r.key, "state": r.state, "status": r.status,
                           "seconds": r.seconds, "path": r.path, "reason": r.reason,
                           "metrics": r.metrics}
                       for n, r in records.items()},
        }
        try:
            write_json(run_dir / "manifest.json", data)
            unwritten.clear()
        except OSError as exc:
            if not unwritten:
                print(OutputError.from_os(exc, str(run_dir / "manifest.json")).line(),
                      file=sys.stderr, flush=True)
            unwritten[:] = [data]

    manifest()
    for name in selected:
        stage = dag.stages[name]
        t0 = time.perf_counter()
        blocked = [n for n in stage.needs if n not in entries]
        if blocked:
            rec = StageRecord(name, "skipped", status="skipped",
                              reason="needs " + ", ".join(blocked))
            records[name] = rec
            _print_line(rec, stage)
            manifest()
            continue
        # a used stage enters the key by its entry's key, or as absent (it failed)
        upstream = {n: keys[n] for n in stage.needs}
        upstream.update({n: keys[n] if n in entries else ABSENT
                         for n in stage.uses if n not in upstream})
        key, key_inputs = stage_key(stage, container, upstream, libraries)
        keys[name] = key
        state = "cached"
        reason = ""
        try:
            held.enter_context(cache.hold(key))  # before the lookup: no window for a prune
            entry, note = (None, None) if name in force else cache.load(name, key)
        except OSError as exc:
            entry, note = None, None
            reason = OutputError.from_os(exc, str(cache.root)).line()
        if note:
            log.warning(note)
        if entry is None and not reason:
            try:
                with cache.lock(key):
                    if name not in force:
                        entry, note = cache.load(name, key)  # computed meanwhile by another
                        if note:
                            log.warning(note)
                    if entry is None:
                        state = "computed"
                        entry, reason = _compute_entry(stage, key, key_inputs, container,
                                                       entries, cache, run_dir, progress)
            except OSError as exc:  # the cache cannot be written (read-only, full)
                entry, reason = None, OutputError.from_os(exc, str(cache.root)).line()
        seconds = time.perf_counter() - t0
        if entry is None:
            rec = StageRecord(name, "failed", key=key, status="failed", seconds=seconds,
                              path=str(run_dir / "failed" / name), reason=reason)
            try:
                rec.metrics = read_json(run_dir / "failed" / name / "metrics.json")
                rec.status = str(rec.metrics.get("status", "failed"))
            except (OSError, ValueError):
                pass
        else:
            entries[name] = entry
            metrics = entry.metrics
            rec = StageRecord(name, state, key=key, status=str(metrics.get("status", "")),
                              seconds=seconds, path=str(entry.path), metrics=metrics)
            link = run_dir / name
            try:
                if not link.exists():
                    # relative: the run folder and its cache move together (outputs/)
                    os.symlink(os.path.relpath(entry.path, run_dir), link,
                               target_is_directory=True)
            except OSError as exc:
                print(OutputError.from_os(exc, str(link)).line(), file=sys.stderr, flush=True)
        records[name] = rec
        _print_line(rec, stage)
        manifest()
    if unwritten:  # the record could not be written: nothing is lost, it is printed
        print("manifest: " + json.dumps(unwritten[0], sort_keys=True), file=sys.stderr,
              flush=True)
    digest.save_memo(imports_memo)
    _report(run_dir, container, cache.root / MEMO / "templates")
    return RunResult(run_dir, records)


def config_yaml(container: dict) -> str:
    """A resolved config as YAML, as ``OmegaConf.to_yaml`` writes it (its settings, and its
    representation of strings, which quotes those that would read back as another type),
    without building OmegaConf's nodes first, and through libyaml's emitter where PyYAML
    has it."""
    import yaml
    from omegaconf._utils import OmegaConfDumper

    return yaml.dump(container, default_flow_style=False, allow_unicode=True,
                     sort_keys=False, Dumper=_dumper(yaml, OmegaConfDumper))


@lru_cache(maxsize=1)
def _dumper(yaml: Any, omegaconf_dumper: type) -> type:
    base = getattr(yaml, "CDumper", None) or yaml.Dumper
    # a value met twice is written twice, as OmegaConf (whose containers share nothing)
    # writes it, never as an anchor and an alias
    dumper = type("ConfigDumper", (base,), {"ignore_aliases": lambda self, data: True})
    dumper.add_representer(str, omegaconf_dumper.str_representer)
    return dumper


def _report(run_dir: Path, container: dict, compiled: Path) -> None:
    """The run's page; a page that cannot be written costs one line, never the run."""
    try:
        write_run_report(run_dir, container, compiled)
    except Exception as exc:
        print(f"report: {run_dir / 'report.html'} not written ({type(exc).__name__}: {exc})",
              file=sys.stderr, flush=True)


def _compute_entry(stage: Stage, key: str, key_inputs: dict, container: dict,
                   entries: dict[str, Entry], cache: Cache, run_dir: Path,
                   progress: bool) -> tuple[Entry | None, str]:
    tmp = cache.new_tmp(stage.name, key)
    node_cfg = OmegaConf.create(_select_nodes(container, stage.reads))
    OmegaConf.set_readonly(node_cfg, True)
    inputs = {n: entries[n] for n in stage.upstream if n in entries}
    ctx = StageContext(stage.name, key, node_cfg, inputs, tmp,
                       progress=progress, dask=dict(container.get("dask") or {}))
    t0 = time.perf_counter()
    wall0 = time.time()
    metrics, reason = _compute(stage, None, ctx)
    seconds = time.perf_counter() - t0
    metrics.setdefault("seconds", seconds)
    task = container.get("task")
    try:
        write_json(tmp / "metrics.json", metrics)
        write_json(tmp / "meta.json", {
            **ctx.meta,
            "stage": stage.name, "key": key, "key_inputs": key_inputs,
            "code_files": [str(p) for p in digest.code_files(stage.module)],
            "library_versions": digest.library_versions(tuple(container["cache"]["libraries"])),
            "task": task.get("name") if isinstance(task, dict) else None,
            "seconds": seconds, "created": wall0, "python": sys.version.split()[0],
            "environment": numerics.environment(),
        })
    except OSError as exc:
        reason = OutputError.from_os(exc).line()
        print(f"{stage.name}: metrics: " + json.dumps(metrics, sort_keys=True, default=str),
              file=sys.stderr, flush=True)
    if reason is None:
        try:
            return cache.commit(tmp, stage.name, key), ""
        except OSError as exc:
            reason = OutputError.from_os(exc).line()
    _keep_failed(tmp, run_dir / "failed" / stage.name)
    return None, reason


def _keep_failed(tmp: Path, dest: Path) -> None:
    """A failed stage's directory goes to the run for inspection (a rename on the same file
    system, so it needs no space); where even that fails it is removed, not left half."""
    try:
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.move(str(tmp), str(dest))
    except OSError as exc:
        print(OutputError.from_os(exc, str(dest)).line() + " (failed stage not kept)",
              file=sys.stderr, flush=True)
        shutil.rmtree(tmp, ignore_errors=True)


__all__ = ["ConfigError", "RunResult", "StageContext", "prepare", "run_pipeline", "stage_key"]
