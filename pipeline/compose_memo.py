"""Composed configs remembered by command line, so that a repeated run skips Hydra's
composition (most of a cached run's time).

A record (``<cache>/.memo/compose/<key>.json``) is keyed by the overrides, the config's
name, the working directory and the versions of Python, Hydra and OmegaConf. It holds the
composed config as Hydra gave it (interpolations unresolved, so ``${oc.env:...}`` and the
like are resolved afresh by every run) and a stamp: the size and modification time of every
file in the search path Hydra composed from, of the project's engine code (the structured
schema, the guard) and of every Hydra plugin. A record whose stamp differs from the files as
they are now is not used: a task file edited since, a new option in a config group, a new
release of a plugin each compose afresh.

A record is written only after the run's config passed every check, into the cache folder
the config itself names (it is written only when the composed config puts the cache where
the command line alone says it is, which is where the next run looks), and never by a run
whose input is bad. Writing it is best effort: a run that cannot write it runs as before.
A remembered config is held to the guard once more (no ``_target_`` outside the DAG's
stages), so that a record edited by hand cannot name code.
"""
from __future__ import annotations

import json
import os
import sys
from importlib import metadata
from pathlib import Path
from typing import Any, Callable, Sequence

from omegaconf import DictConfig, OmegaConf

from pipeline.cache import MEMO
from pipeline.digest import canonical_json, sha256
from pipeline.guard import stray_targets

#: the record's format: a record in another format is ignored
VERSION = 1


def _override_value(args: Sequence[str], key: str) -> str | None:
    """The value the last override of ``key`` gives (``key=``, ``+key=``, ``++key=``)."""
    value = None
    for a in args:
        k, eq, v = a.partition("=")
        if eq and k.lstrip("+") == key:
            value = v.strip().strip("'\"")
    return value


def cache_root(args: Sequence[str]) -> Path | None:
    """Where the run's cache is, as far as the command line says: ``cache.dir``, else
    ``<paths.outputs>/cache`` (``outputs`` by default); None when a value is an
    interpolation, which only the composed config can resolve."""
    cache_dir = _override_value(args, "cache.dir")
    outputs = _override_value(args, "paths.outputs") or "outputs"
    chosen = cache_dir if cache_dir not in (None, "", "null") else None
    if "${" in (chosen or outputs):
        return None
    root = Path(chosen) if chosen else Path(outputs) / "cache"
    return root.expanduser().resolve()


def composed_cache_root(container: dict) -> Path:
    """Where a composed and resolved config puts the cache (the runner's rule)."""
    c = container.get("cache") or {}
    if c.get("dir"):
        return Path(c["dir"]).expanduser().resolve()
    return (Path(container["paths"]["outputs"]).expanduser().resolve() / "cache")


def _key(args: Sequence[str], config_name: str) -> str:
    versions = {}
    for dist in ("hydra-core", "omegaconf"):
        try:
            versions[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            versions[dist] = "absent"
    return sha256(canonical_json({
        "args": list(args), "config_name": config_name, "cwd": os.getcwd(),
        "python": sys.version, "versions": versions}))


def _code_dirs() -> list[str]:
    """The engine's package and every folder of the ``hydra_plugins`` namespace: code that
    shapes what a composition gives (schemas, guard, plugins' search paths and configs)."""
    dirs = [str(Path(__file__).resolve().parent)]
    try:
        import hydra_plugins

        dirs += [str(Path(p).resolve()) for p in hydra_plugins.__path__]
    except ImportError:
        pass
    return dirs


#: a search path with more files than this is not stamped (its runs compose every time):
#: stamping it would cost what composing costs
MAX_FILES = 5000
#: the files of a search path a composition can read (Hydra reads YAML only)
CONFIG_SUFFIXES = (".yaml", ".yml")


def stamp(sources: Sequence[str], code: Sequence[str]) -> str | None:
    """A digest of the path, size and modification time of every config file under the
    search-path folders ``sources`` and of every file under the code folders ``code``
    (Python's byte-code folders left out); None where there are too many to stamp."""
    rows: list[list] = []
    for kind, dirs in (("config", sources), ("code", code)):
        for d in sorted(set(dirs)):
            for root, subdirs, files in os.walk(d):
                subdirs[:] = sorted(s for s in subdirs if s != "__pycache__")
                for name in sorted(files):
                    if kind == "config" and not name.endswith(CONFIG_SUFFIXES):
                        continue
                    path = os.path.join(root, name)
                    try:
                        st = os.stat(path)
                    except OSError:
                        continue
                    rows.append([kind, path, st.st_size, st.st_mtime_ns])
                if len(rows) > MAX_FILES:
                    return None
    return sha256(canonical_json(rows))


#: a package config source whose files the versions in the key stand for
VERSIONED_PACKAGES = ("hydra.conf",)


def source_dirs(sources: Sequence[str]) -> list[str] | None:
    """The folders behind Hydra's config sources (``scheme://path``): a file source's
    folder, a package source's package folder; the structured source is code, stamped with
    the engine. None where a source's folder cannot be found (nothing is remembered)."""
    from importlib.util import find_spec

    out = []
    for src in sources:
        scheme, _, path = src.partition("://")
        if scheme == "file":
            out.append(str(Path(path).expanduser().resolve()))
        elif scheme == "pkg":
            if path in VERSIONED_PACKAGES:
                continue
            try:
                spec = find_spec(path)
            except (ImportError, ValueError):
                return None
            if spec is None or not spec.submodule_search_locations:
                return None
            out += [str(Path(p).resolve()) for p in spec.submodule_search_locations]
        elif scheme != "structured":
            return None
    return out


def _record_path(root: Path, key: str) -> Path:
    return root / MEMO / "compose" / f"{key}.json"


def load(args: Sequence[str], config_name: str = "config") -> DictConfig | None:
    """The config composed earlier from the same command line and the same files, or None."""
    root = cache_root(args)
    if root is None:
        return None
    try:
        rec = json.loads(_record_path(root, _key(args, config_name)).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(rec, dict) or rec.get("version") != VERSION \
            or not isinstance(rec.get("config"), dict):
        return None
    now = stamp([str(d) for d in rec.get("sources") or []], _code_dirs())
    if now is None or rec.get("stamp") != now:
        return None
    if stray_targets(rec["config"]):  # never written so: composed afresh, the guard says why
        return None
    cfg = OmegaConf.create(rec["config"])
    if not isinstance(cfg, DictConfig):
        return None
    OmegaConf.set_struct(cfg, True)  # as Hydra's composition leaves it
    return cfg


def store(args: Sequence[str], cfg: DictConfig, container: dict, sources: Sequence[str],
          config_name: str = "config") -> None:
    """Remember ``cfg``, composed from ``args`` out of Hydra's config ``sources``
    (``scheme://path``), whose checked and resolved container is ``container``."""
    root = cache_root(args)
    dirs = source_dirs(sources)
    if root is None or dirs is None or root != composed_cache_root(container):
        return
    now = stamp(dirs, _code_dirs())
    if now is None:
        return
    path = _record_path(root, _key(args, config_name))
    rec = {"version": VERSION, "sources": dirs, "stamp": now,
           "config": OmegaConf.to_container(cfg, resolve=False)}
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_text(json.dumps(rec))  # in order: the config's order is its meaning
        os.replace(tmp, path)
    except (OSError, TypeError, ValueError):
        tmp.unlink(missing_ok=True)


def compose_or_load(args: Sequence[str], compose: Callable[..., Any],
                    config_name: str = "config") -> tuple[DictConfig, list[str] | None]:
    """The config for ``args``: remembered, or composed by ``compose(args, config_name,
    sources=list)`` which fills ``sources`` with the config sources it composed from. The
    second value is those sources for :func:`store`, or None when nothing is to be stored
    (the config was remembered)."""
    cfg = load(args, config_name)
    if cfg is not None:
        return cfg, None
    sources: list[str] = []
    return compose(args, config_name, sources=sources), sources
