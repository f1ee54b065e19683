"""The Hydra application: ``python -m pipeline [overrides]``."""
from __future__ import annotations

import sys
from typing import Any, Sequence

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig

from pipeline import schema  # noqa: F401  (registers the structured config)
from pipeline.errors import ConfigError
from pipeline.paths import CONF_DIR
from pipeline.runner import prepare, run_pipeline

#: config groups whose options are files under conf/<group>/
GROUPS = ("task", "object", "hand", "stage", "profile", "pipeline")


class PipelineFailed(RuntimeError):
    """A stage failed; raised inside multirun jobs so the launcher reports them."""


def _multirun() -> bool:
    try:
        return HydraConfig.get().mode == RunMode.MULTIRUN
    except ValueError:
        return False


def task_function(cfg: DictConfig) -> dict[str, Any]:
    try:
        prepared = prepare(cfg)
    except ConfigError as exc:
        if _multirun():
            raise
        print(exc.line(), file=sys.stderr)
        sys.exit(2)
    result = run_pipeline(cfg, prepared)
    print(f"run directory: {result.run_dir}", flush=True)
    summary = {"run_dir": str(result.run_dir), "ok": result.ok,
               "stages": {n: {"state": r.state, "key": r.key, "status": r.status}
                          for n, r in result.records.items()}}
    if not result.ok:
        failed = [f"{n} ({r.reason})" for n, r in result.records.items() if r.state == "failed"]
        if _multirun():
            raise PipelineFailed("failed: " + "; ".join(failed))
        print("failed: " + "; ".join(failed), file=sys.stderr)
        sys.exit(1)
    return summary


hydra_main = hydra.main(version_base="1.3", config_path=str(CONF_DIR),
                        config_name="config")(task_function)


def group_options(group: str) -> list[str]:
    return sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))


def explain(exc: BaseException) -> str:
    """One line, naming the key, for an error Hydra or OmegaConf raised while composing."""
    from hydra.errors import MissingConfigException, OverrideParseException

    if isinstance(exc, ConfigError):
        return exc.line()
    if isinstance(exc, MissingConfigException):
        missing = getattr(exc, "missing_cfg_file", "") or ""
        group = missing.rsplit("/", 1)[0] if "/" in missing else ""
        if group in GROUPS:
            name = missing.rsplit("/", 1)[1]
            return ConfigError(group, "allowed: " + ", ".join(group_options(group)),
                               name).line()
        return f"config error: {str(exc).splitlines()[0]}"
    if isinstance(exc, OverrideParseException):
        return f"config error: override {exc.override!r}: {str(exc.message).splitlines()[0]}"
    cause = exc
    while cause.__cause__ is not None and not hasattr(cause, "full_key"):
        cause = cause.__cause__
    full_key = getattr(cause, "full_key", None)
    msg = str(getattr(cause, "msg", None) or cause).strip().splitlines()
    first = msg[0] if msg else type(cause).__name__
    if full_key:
        if "not in struct" in first or "not in" in first and "Key" in first:
            return f"config error: {full_key}: unknown key"
        return f"config error: {full_key}: {first}"
    return f"config error: {first}"


def _plain_run(args: Sequence[str]) -> bool:
    return not any(a.startswith("-") for a in args)


def compose_config(args: Sequence[str]) -> DictConfig:
    """Compose the config as Hydra's app would, from the same files and overrides."""
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose("config", overrides=list(args))


def run_plain(args: Sequence[str]) -> int:
    """A single run: compose once, check everything, then run; bad input exits 2."""
    try:
        cfg = compose_config(args)
        prepared = prepare(cfg)
    except Exception as exc:
        print(explain(exc), file=sys.stderr)
        return 2
    result = run_pipeline(cfg, prepared)
    print(f"run directory: {result.run_dir}", flush=True)
    if not result.ok:
        failed = [f"{n} ({r.reason})" for n, r in result.records.items() if r.state == "failed"]
        print("failed: " + "; ".join(failed), file=sys.stderr)
        return 1
    return 0


def main() -> None:
    """Plain overrides run directly on the composed config (one composition, nothing written
    before validation); flags (``-m``, ``--cfg``, ``--help``, ...) go through Hydra's app."""
    args = sys.argv[1:]
    if _plain_run(args):
        sys.exit(run_plain(args))
    hydra_main()
