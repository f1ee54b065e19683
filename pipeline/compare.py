"""One task with several hands, side by side.

    python -m pipeline.compare task=egg_rotate hands=[designed,karlsruhe,dlr2,human] \\
        [workers=2] [overrides ...]

Runs the task once per hand (``hand=<name>``) as one sweep on the Dask launcher, then writes
``compare.html`` in the sweep's folder (``<paths.outputs>/compare/<task>_<time>/``, beside
the sweep report): a row per hand with the figures the DAG's ``comparison`` function gives
(``conf/pipeline/default.yaml``), the reason where a hand cannot do the task, each
row linked to its run's report, and the figures' plots. ``compare.json`` holds the same
table. Every hand's config is composed and checked before anything runs: bad input is one
line and exit code 2, with nothing written.
"""
from __future__ import annotations

import importlib
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Sequence

from omegaconf import OmegaConf

from pipeline.errors import ConfigError

DEFAULT_HANDS = ("designed", "karlsruhe", "dlr2", "human")


def hand_names() -> list[str]:
    from pipeline.compose import group_options

    return group_options("hand")


def parse(argv: Sequence[str]) -> tuple[list[str], int, list[str]]:
    """(hands, workers, the overrides every run shares)."""
    hands, workers, rest = list(DEFAULT_HANDS), 2, []
    for a in argv:
        if a.startswith("hands="):
            hands = [h.strip() for h in a[6:].strip().strip("[]").split(",") if h.strip()]
        elif a.startswith("workers="):
            try:
                workers = int(a[8:])
            except ValueError:
                raise ConfigError("workers", "a whole number of Dask workers, at least 1",
                                  a[8:]) from None
            if workers < 1:
                raise ConfigError("workers", "a whole number of Dask workers, at least 1",
                                  workers)
        elif a.startswith("-"):
            raise ConfigError(a, "plain overrides only (key=value); the comparison is a "
                              "sweep of its own")
        elif a.split("=", 1)[0].lstrip("+~").split(".")[0] in ("hand", "hydra/launcher"):
            raise ConfigError(a.split("=", 1)[0], "set by the comparison (hands=[...] names "
                              "the hands)")
        else:
            rest.append(a)
    known = hand_names()
    if not hands:
        raise ConfigError("hands", "a list of hands, from: " + ", ".join(known), [])
    for i, h in enumerate(hands):
        if h not in known:
            raise ConfigError(f"hands[{i}]", "allowed: " + ", ".join(known), h)
        if h in hands[:i]:
            raise ConfigError(f"hands[{i}]", "each hand once", h)
    return hands, workers, rest


def check(hands: list[str], overrides: list[str]) -> tuple[Any, dict[str, str]]:
    """Each hand's run composed and validated (nothing runs): the first runnable hand's
    config, and the hands that cannot take the task with why (their config is refused for
    the hand, such as too few fingers for its contacts: a finding for the page, not bad
    input). Any other error is the command's."""
    from pipeline.compose import checked_config

    first, refused = None, {}
    for h in hands:
        try:
            cfg = checked_config([*overrides, f"hand={h}"])
        except ConfigError as exc:
            if not (exc.key == "hand" or exc.key.startswith("hand.")):
                raise
            refused[h] = exc.line().removeprefix("config error: ")
            continue
        first = first if first is not None else cfg
    if first is None:
        raise ConfigError("hands", "none of them can take the task: "
                          + "; ".join(f"{h}: {r}" for h, r in refused.items()))
    return first, refused


def collect(sweep_dir: Path) -> dict[str, Path | None]:
    """hand -> its run directory (None where the job left no run)."""
    from pipeline.report.jobs import JOB_FILE

    out: dict[str, Path | None] = {}
    for job in sorted((p for p in sweep_dir.iterdir() if p.name.isdigit()),
                      key=lambda p: int(p.name)):
        try:
            rec = json.loads((job / JOB_FILE).read_text())
        except (OSError, ValueError):
            continue
        hand = next((o.split("=", 1)[1] for o in rec.get("overrides", [])
                     if o.startswith("hand=")), None)
        if hand is not None:
            out[hand] = Path(rec["run_dir"]) if rec.get("run_dir") else None
    return out


def write(sweep_dir: Path, task: str, hands: list[str], runs: dict[str, Path | None],
          cfg: Any, shared: list[str], refused: dict[str, str] | None = None) -> Path:
    """compare.html, compare.json and the plots, from the runs the sweep left."""
    from pipeline import api
    from pipeline.compose import compose_config
    from pipeline.dag import load_target
    from pipeline.report.render import write_page

    figures = load_target(str(cfg.pipeline.get("comparison") or ""), "pipeline.comparison")
    module = importlib.import_module(figures.__module__)
    rows, series = [], {}
    for h in hands:
        where = runs.get(h)
        if h in (refused or {}):
            hand_cfg = OmegaConf.to_container(compose_config([*shared, f"hand={h}"]).hand,
                                              resolve=True)
            rows.append({"hand": h, "figures": module.unrun(hand_cfg) if hasattr(
                module, "unrun") else {}, "report": "",
                "reason": f"the hand cannot take the task ({refused[h]})"})
            series[h] = None
            continue
        if where is None or not (where / "manifest.json").is_file():
            rows.append({"hand": h, "figures": {}, "reason": "the run did not start "
                         "(its Dask job failed)", "report": ""})
            series[h] = None
            continue
        fig = figures(api.load(where))
        report = where / "report.html"
        rows.append({"hand": h, "figures": fig["row"], "reason": fig["reason"],
                     "report": str(report.relative_to(sweep_dir)) if report.is_file()
                     and report.is_relative_to(sweep_dir) else str(report)})
        series[h] = fig["epsilon"]
    columns = list(next((r["figures"] for r in rows if r["figures"]), {}))
    plots = []
    if hasattr(module, "epsilon_figure"):
        module.epsilon_figure(sweep_dir / "epsilon.png", series, f"{task}: epsilon along the "
                              "motion")
        plots.append("epsilon.png")
    (sweep_dir / "compare.json").write_text(json.dumps(
        {"task": task, "overrides": shared, "hands": rows}, indent=2, default=str) + "\n")
    labels = {c: getattr(module, "LABELS", {}).get(c, c) for c in columns}
    return write_page(sweep_dir / "compare.html", "compare.html.j2",
                      title=f"{task}: hands compared", task=task, shared=shared, rows=rows,
                      columns=columns, labels=labels, plots=plots, sweep_dir=str(sweep_dir))


def main(argv: Sequence[str]) -> int:
    try:
        hands, workers, overrides = parse(argv)
        cfg, refused = check(hands, overrides)
    except ConfigError as exc:
        print(exc.line(), file=sys.stderr)
        return 2
    task = str(cfg.task.name)
    stamp = time.strftime("%Y-%m-%d_%H-%M-%S")
    sweep_dir = Path(str(cfg.paths.outputs)).resolve() / "compare" / f"{task}_{stamp}"
    runnable = [h for h in hands if h not in refused]
    cmd = [sys.executable, "-m", "pipeline", "-m", *overrides, f"hand={','.join(runnable)}",
           "hydra/launcher=dask", f"hydra.launcher.n_workers={workers}",
           f"hydra.sweep.dir={sweep_dir}"]
    for h, why in refused.items():
        print(f"{h}: not run, the hand cannot take the task ({why})", flush=True)
    print(f"{len(runnable)} runs of {task} ({', '.join(runnable)}) on {workers} Dask workers",
          flush=True)
    sweep_dir.mkdir(parents=True)
    # the stage lines on the terminal; a hand that fails is a finding, so its traceback goes
    # to the log rather than the terminal
    with open(sweep_dir / "sweep.log", "w") as log:
        code = subprocess.call(cmd, stderr=log)
    runs = collect(sweep_dir)
    if not runs:
        print(f"the sweep ran no job (exit code {code}); see {sweep_dir / 'sweep.log'}",
              file=sys.stderr)
        return code or 1
    page = write(sweep_dir, task, hands, runs, cfg, overrides, refused)
    for r in json.loads((sweep_dir / "compare.json").read_text())["hands"]:
        print(f"  {r['hand']:<10} {r['reason'] or 'plan valid, simulation succeeds'}")
    print(f"comparison page: {page}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
