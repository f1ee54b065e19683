"""The Hydra application: ``python -m pipeline [overrides]``."""
from __future__ import annotations

import logging
import sys
from typing import Any, Sequence

from omegaconf import DictConfig

from pipeline import objective, schema
from pipeline.compose import checked_config, compose_config, explain, group_options
from pipeline.errors import ConfigError, OutputError
from pipeline.paths import CONF_DIR
from pipeline.report.jobs import record_hydra_job
from pipeline.runner import prepare, run_pipeline

log = logging.getLogger(__name__)

class PipelineFailed(RuntimeError):
    """A stage failed; raised inside multirun jobs so the launcher reports them."""


# Hydra is imported where it is used: a run whose composed config is remembered
# (pipeline.compose_memo) never needs it.


def _multirun() -> bool:
    if "hydra" not in sys.modules:  # no Hydra loaded: no Hydra app around
        return False
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    try:
        return HydraConfig.get().mode == RunMode.MULTIRUN
    except ValueError:
        return False


def _job_log() -> Any:
    """In a multirun, the job's lines also go to Hydra's job log in its job folder
    (``multirun/<stamp>/<num>/<job name>.log``); elsewhere nothing more."""
    from contextlib import nullcontext
    from pathlib import Path

    from pipeline import logs

    if not _multirun():
        return nullcontext()
    from hydra.core.hydra_config import HydraConfig

    hc = HydraConfig.get()
    folder = Path(hc.runtime.output_dir)
    folder.mkdir(parents=True, exist_ok=True)
    return logs.to_file(folder / f"{hc.job.name}.log")


def _sweeper() -> Any:
    """The multirun's sweeper config (``hydra.sweeper``), or None outside a multirun."""
    if "hydra" not in sys.modules:
        return None
    from hydra.core.hydra_config import HydraConfig

    try:
        return HydraConfig.get().sweeper
    except ValueError:
        return None


def optimising(sweeper: Any) -> bool:
    """Whether a sweeper reads the task function's value (any but Hydra's basic sweeper)."""
    return sweeper is not None and "BasicSweeper" not in str(sweeper.get("_target_", ""))


def _objective(result: Any, name: str | None, maximize: bool = False) -> float:
    """The run's objective value (the worst one where it has none), and its line."""
    value, why = objective.value(result.metrics(),
                                 {n: r.state for n, r in result.records.items()}, name, maximize)
    if name is not None:
        log.info(objective.line(name, value, why))
    return value


def task_function(cfg: DictConfig) -> float:
    """One job: returns its objective (:mod:`pipeline.objective`), which an optimising
    sweeper minimises or maximises. A failed run raises in a basic multirun (the launcher
    reports it); under an optimising sweeper it returns the worst value instead, so one bad
    design does not end the study."""
    multirun = _multirun()
    sweeper = _sweeper() if multirun else None
    optimise = optimising(sweeper)
    try:
        prepared = prepare(cfg)
        name = objective.resolve(prepared[0], list(prepared[1].stages), prepared[2],
                                 required=optimise)
    except ConfigError as exc:
        if multirun:
            raise
        print(exc.line(), file=sys.stderr)
        sys.exit(2)
    with _job_log():
        result = run_pipeline(cfg, prepared)
        if multirun:  # the job's folder points at its run, for the sweep report
            record_hydra_job(result)
        log.info(f"run directory: {result.run_dir}")
        value = _objective(result, name, objective.maximizing(sweeper))
    if not result.ok:
        failed = [f"{n} ({r.reason})" for n, r in result.records.items() if r.state == "failed"]
        if multirun and not optimise:
            raise PipelineFailed("failed: " + "; ".join(failed))
        print("failed: " + "; ".join(failed), file=sys.stderr, flush=True)
        if not multirun:
            sys.exit(1)
    return value


def hydra_main() -> None:
    """Hydra's app over :func:`task_function` (multiruns, ``--cfg``, ``--help``, ...)."""
    import hydra

    schema.register()
    hydra.main(version_base="1.3", config_path=str(CONF_DIR),
               config_name="config")(task_function)()


def _plain_run(args: Sequence[str]) -> bool:
    return not any(a.startswith("-") for a in args)


def run_plain(args: Sequence[str]) -> int:
    """A single run: compose once, check everything, then run; bad input exits 2."""
    from pipeline import compose_memo

    try:
        # remembered only from a command line whose overrides and files passed the guard
        cfg, sources = compose_memo.compose_or_load(args, compose_config)
        prepared = prepare(cfg)
    except Exception as exc:
        print(explain(exc, args), file=sys.stderr)
        return 2
    try:
        result = run_pipeline(cfg, prepared)
    except ConfigError as exc:  # a path the run would write outside its folder
        print(exc.line(), file=sys.stderr)
        return 2
    except OutputError as exc:
        print(exc.line(), file=sys.stderr)
        return 1
    if sources is not None:  # composed afresh, and good: remembered for the next run
        compose_memo.store(args, cfg, prepared[0], sources)
    log.info(f"run directory: {result.run_dir}")
    _objective(result, objective.resolve(prepared[0], list(prepared[1].stages), prepared[2]))
    if not result.ok:
        failed = [f"{n} ({r.reason})" for n, r in result.records.items() if r.state == "failed"]
        print("failed: " + "; ".join(failed), file=sys.stderr)
        return 1
    return 0


def _hydra_args(args: Sequence[str]) -> Any:
    from hydra._internal.utils import get_args_parser

    return get_args_parser().parse_args(list(args))


def _with_config_dir(overrides: list[str], config_dir: str | None) -> list[str]:
    """``--config-dir D`` as the search-path entry Hydra's app would add for it."""
    if not config_dir:
        return overrides
    from pathlib import Path

    entry = f"file://{Path(config_dir).expanduser().resolve()}"
    out, merged = [], False
    for ov in overrides:
        key, _, value = ov.partition("=")
        if key.lstrip("+") == "hydra.searchpath" and value.strip().startswith("["):
            inner = value.strip()[1:-1].strip()
            out.append(f"{key}=[{entry}{', ' + inner if inner else ''}]")
            merged = True
        else:
            out.append(ov)
    return out if merged else out + [f"hydra.searchpath=[{entry}]"]


def sweep_jobs(overrides: Sequence[str]) -> list[list[str]]:
    """The jobs a basic-sweeper multirun would launch: Hydra's overrides, which every job
    shares, plus each job's own overrides (Hydra's BasicSweeper split)."""
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parsed = OverridesParser.create().parse_overrides(list(overrides))
    shared = [o.input_line for o in parsed if o.is_hydra_override()]
    task = [o for o in parsed if not o.is_hydra_override()]
    (batch,) = BasicSweeper.split_arguments(task, None)
    return [shared + list(job) for job in batch]


def precheck(args: Sequence[str]) -> int:
    """Before Hydra's app runs (``-m``, ``--cfg``, ...): the command line and every file it
    selects are checked by :mod:`pipeline.guard`, and a multirun's every job is composed and
    validated, so that a bad job stops the sweep before the first job runs. Returns the exit
    code: 0 to go on, 2 after printing one line per bad job."""
    try:
        ns = _hydra_args(args)
    except SystemExit:
        return 0  # argparse has said what is wrong; Hydra's app will say it again
    if ns.help or ns.hydra_help or ns.shell_completion or ns.info:
        return 0
    overrides = _with_config_dir(list(ns.overrides or []), ns.config_dir)
    name = ns.config_name or "config"
    try:
        if not ns.multirun:
            compose_config(overrides, name)
            return 0
        sweeper = [o.split("=", 1)[1].strip() for o in overrides
                   if o.split("=", 1)[0].lstrip("+") == "hydra/sweeper"]
        if sweeper and sweeper[-1] != "basic":
            check_optimising_sweep(overrides, name)
            return 0
        jobs = sweep_jobs(overrides)
    except Exception as exc:
        print(explain(exc, overrides), file=sys.stderr)
        return 2
    bad = []
    for i, job in enumerate(jobs):
        try:
            prepare(compose_config(job, name))
        except Exception as exc:
            own = [o for o in job if not o.startswith("hydra")]
            bad.append(f"job #{i} ({' '.join(own)}): {explain(exc, job)}")
    for line in bad:
        print(line, file=sys.stderr)
    if bad:
        print(f"{len(bad)} of {len(jobs)} jobs are invalid; none was launched", file=sys.stderr)
        return 2
    return 0


def check_optimising_sweep(overrides: Sequence[str], config_name: str = "config") -> None:
    """An optimising sweeper's jobs are not known before it runs: what is fixed is checked
    instead. The command line names no code (:mod:`pipeline.guard`); the config without the
    swept values (each swept key at its default) composes and validates, with an objective
    whose stage the run selects; and every swept key exists. Raises what :func:`explain`
    turns into one line."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from omegaconf import OmegaConf

    from pipeline import guard
    from pipeline.validate import did_you_mean

    guard.check_overrides(overrides)
    parsed = OverridesParser.create().parse_overrides(list(overrides))
    fixed, swept = [], []
    for ov in parsed:
        key = ov.key_or_group
        if ov.is_sweep_override():
            swept.append(key)
        elif not ov.is_hydra_override() or key == "hydra.searchpath":
            fixed.append(ov.input_line)
    cfg = compose_config(fixed, config_name)
    container, dag, selected, _ = prepare(cfg)
    objective.resolve(container, list(dag.stages), selected, required=True)
    for key in swept:
        parent, _, leaf = key.rpartition(".")
        node = OmegaConf.select(cfg, parent) if parent else cfg
        if not (hasattr(node, "keys") and leaf in node.keys()):
            options = [str(k) for k in node.keys()] if hasattr(node, "keys") else []
            raise ConfigError(key, f"unknown key {key!r}{did_you_mean(leaf, options)}")


SWEEPER_PARAMS = "hydra.sweeper.params."


def sweeper_params_as_overrides(args: Sequence[str]) -> list[str]:
    """``hydra.sweeper.params.<key>=<range>`` as the plain override ``<key>=<range>``, which
    the sweepers read the same way (Hydra's basic, Optuna and Nevergrad sweepers add the
    command line's sweep overrides to their ``params``). Written as Hydra's own config it
    fails: Hydra refuses a sweep in an override of its config, and ``params`` is unset, so
    a nested key (``stage.synthesis.weights.torque``) has no node to go into."""
    out = []
    for arg in args:
        key, eq, text = arg.partition("=")
        if eq and key.lstrip("+").startswith(SWEEPER_PARAMS) \
                and len(key.lstrip("+")) > len(SWEEPER_PARAMS):
            arg = f"{key.lstrip('+')[len(SWEEPER_PARAMS):]}={text}"
        out.append(arg)
    return out


def entry(args: Sequence[str]) -> int:
    """The command line ``python -m pipeline ARGS``, returning its exit code. Plain overrides
    run directly on the composed config (one composition, nothing written before
    validation); flags (``-m``, ``--cfg``, ``--help``, ...) go through Hydra's app, after
    :func:`precheck` (Hydra's app may end the process itself)."""
    from pipeline import logs, numerics

    args = list(args)
    try:
        numerics.mode()
    except ConfigError as exc:
        print(exc.line(), file=sys.stderr)
        return 2
    if any(a.split("=", 1)[0].lstrip("+~") == "multitask" for a in args):
        from pipeline.multitask import main as multitask

        logs.console()
        return multitask(args)
    if _plain_run(args):
        logs.console()  # Hydra's app configures logging itself (hydra/job_logging)
        return run_plain(args)
    args = sweeper_params_as_overrides(args)
    code = precheck(args)
    if code:
        return code
    sys.argv[1:] = args
    hydra_main()
    return 0


def main() -> None:
    code = entry(sys.argv[1:])
    # the run is over and what it wrote is closed: the interpreter's last collection need
    # not walk every object of every library loaded (a tenth of a cached run's time)
    import gc

    gc.freeze()
    sys.exit(code)
