"""What config may set: data files and overrides describe a task, they never name code.

A task, object, hand, stage, profile or pipeline file may be shared between users, so it must
not be able to run code or write files when someone runs it. Hydra instantiates what
``hydra.callbacks`` names at the start of every run and multirun, configures logging from
``hydra.job_logging`` (whose handlers can name factories), and picks the launcher and sweeper
from ``hydra.launcher``/``hydra.sweeper``; the pipeline imports what ``_target_`` names. So:

- no config file other than the primary config (``conf/config.yaml``, or the one the command
  line names) may set anything under ``hydra``, or select a ``hydra/...`` group option in
  its defaults list: the launcher, sweeper and callbacks come only from the project's own
  ``conf/hydra`` choices and the command line's ``hydra/<group>=<option>``;
- no config file and no override may set a ``_target_`` anywhere but
  ``pipeline.stages.<stage>._target_`` (which :func:`pipeline.dag.check_target` confines to
  the allowed packages);
- no override may set ``hydra.callbacks`` (choose a callbacks group option instead), nor a
  sweeper option that names a callable (the Optuna sweeper's ``custom_search_space``, which
  it instantiates).

Everything here runs before Hydra composes the run's config for real, so nothing a config
file names is ever instantiated.
"""
from __future__ import annotations

import re
from typing import Any, Iterable, Sequence

from pipeline.errors import ConfigError

#: the one place a ``_target_`` may appear: a DAG stage's callable
DAG_TARGET = re.compile(r"pipeline\.stages\.[^.]+\._target_")
#: sweeper options whose value is a dotted path the sweeper imports and calls
CODE_KEYS = ("hydra.sweeper.custom_search_space",)
WHY_HYDRA = ("a config file may not set hydra.* or select a hydra/ option (the launcher, "
             "sweeper and callbacks come only from the project's conf/hydra choices and the "
             "command line's hydra/<group>=<option>)")


def _targets(node: Any, prefix: str) -> Iterable[str]:
    """Dotted paths of every ``_target_`` key in a plain container."""
    if isinstance(node, dict):
        for k, v in node.items():
            path = f"{prefix}.{k}" if prefix else str(k)
            if k == "_target_":
                yield path
            yield from _targets(v, path)
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _targets(v, f"{prefix}[{i}]")


def _has(node: Any, dotted: str) -> bool:
    """Whether a plain container holds the dotted path."""
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return False
        node = node[part]
    return True


def check_overrides(overrides: Sequence[str]) -> None:
    """The command line's overrides set no callable and no callback."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    try:
        parsed = OverridesParser.create().parse_overrides(list(overrides))
    except Exception:  # malformed: composition reports it with its own message
        return
    for ov in parsed:
        key = ov.key_or_group
        if key == "hydra.callbacks" or key.startswith("hydra.callbacks."):
            raise ConfigError(key, "callbacks are chosen with hydra/callbacks=<option> from "
                              "the project's conf/hydra, not set by an override")
        if key in CODE_KEYS:
            raise ConfigError(key, "names a callable, which no override may set; give the "
                              "search space as hydra.sweeper.params.<key>=<range>")
        if "_target_" in key.split(".") and not DAG_TARGET.fullmatch(key):
            raise ConfigError(key, "no override may set a _target_ (only "
                              "pipeline.stages.<stage>._target_ names a callable)")
        if ov.is_sweep_override():
            continue
        try:
            value = ov.value()
        except Exception:
            continue
        for code in CODE_KEYS:
            if code.startswith(key + ".") and _has(value, code[len(key) + 1:]):
                raise ConfigError(code, "names a callable, which no override may set")
        for path in _targets(value, key):
            if not DAG_TARGET.fullmatch(path):
                raise ConfigError(path, "no override may set a _target_ (only "
                                  "pipeline.stages.<stage>._target_ names a callable)")


def check_sources(config_name: str, overrides: Sequence[str]) -> None:
    """Every config file the composition would load, read as written, before composing.

    Needs an initialised Hydra (``initialize_config_dir``); uses Hydra's own defaults-list
    computation, so the files checked are exactly the files the run would merge."""
    from hydra._internal.defaults_list import create_defaults_list
    from hydra.core.global_hydra import GlobalHydra
    from omegaconf import OmegaConf

    from pipeline import schema

    schema.register()  # the structured config the primary config's defaults name

    loader = GlobalHydra.instance().config_loader()
    parsed, repo = loader._parse_overrides_and_create_caching_repo(  # type: ignore[attr-defined]
        config_name, list(overrides))
    defaults = create_defaults_list(repo=repo, config_name=config_name, overrides_list=parsed,
                                    prepend_hydra=True, skip_missing=False)
    seen: set[str] = set()
    for d in defaults.defaults:
        path = d.config_path
        if path is None or path in seen or d.primary or path.split("/")[0] == "hydra":
            continue
        seen.add(path)
        loaded = repo.load_config(config_path=path)
        if loaded is None:
            continue
        package = d.package or ""
        name = path
        for item in loaded.defaults_list or []:
            target = str(getattr(item, "group", None) or getattr(item, "path", None) or "")
            if target.lstrip("/").split("/")[0] == "hydra":
                raise ConfigError(f"{name}: defaults: {target}", WHY_HYDRA)
        body = OmegaConf.to_container(loaded.config, resolve=False)
        if not isinstance(body, dict):
            continue
        body.pop("defaults", None)
        placed = _nest(package, body) if package else body
        if "hydra" in placed:
            raise ConfigError(f"{name}: hydra", WHY_HYDRA)
        for where in _targets(placed, ""):
            if not DAG_TARGET.fullmatch(where):
                raise ConfigError(f"{name}: {where}", "a config file may not set a _target_ "
                                  "(only pipeline.stages.<stage>._target_ names a callable)")


def stray_targets(container: Any) -> list[str]:
    """Every ``_target_`` of a plain container that is not a DAG stage's callable (none in a
    config that passed :func:`check_sources` and :func:`check_overrides`)."""
    return [p for p in _targets(container, "") if not DAG_TARGET.fullmatch(p)]


def _nest(package: str, body: dict) -> dict:
    """``body`` placed at the dotted ``package``."""
    node: dict = body
    for part in reversed(package.split(".")):
        node = {part: node}
    return node
