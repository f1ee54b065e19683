"""One hand for several tasks.

    python -m pipeline multitask=[vertical_flip,translate,sphere_rotate] [overrides ...]
    python -m pipeline multitask=flip_translate_rotate        # a named set, conf/multitask/

Every task's plan runs up to its floating stage (cached as usual); then one design over all
of them (the DAG's ``shared_design`` function: one morphology, each task with its own joint
poses and contact points) is computed once and cached under ``<cache.dir>/shared_design``;
then each task runs its whole DAG with that hand (``hand.kind: shared``), and each task's own
designed hand (up to synthesis) for comparison. The page ``multitask.html`` (and
``multitask.json``) in ``<paths.outputs>/multitask/<set>_<time>/`` gives joints per finger of
the shared hand against each single-task hand, and each task's whole-hand validity and
simulated success with the shared hand. Every task's config is composed and checked before
anything runs: bad input is one line and exit code 2, with nothing written.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any, Sequence

from omegaconf import OmegaConf

from pipeline.errors import ConfigError

DESIGN_STAGE = "shared_design"


def tasks_of(value: str) -> tuple[str, list[str]]:
    """(the set's name, its tasks) from ``[a,b,c]`` or a named set in conf/multitask."""
    from pipeline.compose import group_options
    from pipeline.paths import CONF_DIR

    value = value.strip()
    if value.startswith("["):
        tasks = [t.strip() for t in value.strip("[]").split(",") if t.strip()]
        name = "_".join(tasks)
    else:
        sets = group_options("multitask")
        if value not in sets:
            raise ConfigError("multitask", "a list of tasks [a,b,...] or a named set, from: "
                              + ", ".join(sets), value)
        node = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "multitask" / f"{value}.yaml"))
        tasks, name = [str(t) for t in (node or {}).get("tasks") or []], value
    known = group_options("task")
    if len(tasks) < 2:
        raise ConfigError("multitask", "at least two tasks", value)
    for i, t in enumerate(tasks):
        if t not in known:
            raise ConfigError(f"multitask[{i}]", "allowed: " + ", ".join(known), t)
        if t in tasks[:i]:
            raise ConfigError(f"multitask[{i}]", "each task once", t)
    return name[:80], tasks


def parse(argv: Sequence[str]) -> tuple[str, list[str], list[str]]:
    name, tasks, rest = "", [], []
    for a in argv:
        key = a.split("=", 1)[0].lstrip("+~")
        if key == "multitask":
            name, tasks = tasks_of(a.split("=", 1)[1])
        elif a.startswith("-"):
            raise ConfigError(a, "plain overrides only (key=value) with multitask")
        elif key in ("task", "hand", "until", "stages"):
            raise ConfigError(key, "set by multitask (one run per task, with the shared "
                              "hand)")
        else:
            rest.append(a)
    return name, tasks, rest


def check(tasks: list[str], overrides: list[str]) -> dict[str, Any]:
    """Every task's config composed and validated; task -> its config."""
    from pipeline.compose import checked_config

    out = {}
    for t in tasks:
        cfg = checked_config([*overrides, f"task={t}"])
        if str(cfg.hand.kind) != "designed":
            raise ConfigError("hand", "multitask designs the hand (hand=designed)",
                              str(cfg.hand.name))
        if cfg.task.get("base") == "auto":
            raise ConfigError(f"task.base ({t})", "one hand for several tasks stands where the "
                              "tasks place it: give each task.base as {pos, rpy_deg, radius}",
                              "auto")
        out[t] = cfg
    budget = next(iter(out.values())).profile.get("shared_design") or {}
    kf = budget.get("keyframes")
    if not (kf == "all" or isinstance(kf, int) and not isinstance(kf, bool) and kf >= 2):
        raise ConfigError("profile.shared_design.keyframes", "all, or an integer >= 2",
                          kf)
    scale = budget.get("iteration_scale")
    if not (isinstance(scale, (int, float)) and not isinstance(scale, bool) and scale > 0):
        raise ConfigError("profile.shared_design.iteration_scale", "a number > 0", scale)
    return out


def design_key(cfgs: dict[str, Any], floating: dict[str, Any]) -> str:
    from pipeline import digest, numerics

    first = next(iter(cfgs.values()))
    node = lambda n: OmegaConf.to_container(n, resolve=True)  # noqa: E731
    fn = str(first.pipeline.get("shared_design"))
    return digest.sha256(digest.canonical_json({
        "floating": {t: e.key for t, e in floating.items()},
        "synthesis": node(first.stage.synthesis), "budget": node(first.profile.shared_design),
        "seed": int(first.seed), "function": fn,
        "code": digest.code_digest(fn.rpartition(".")[0]),
        "libraries": digest.library_majors(tuple(first.cache.libraries)),
        "numerics": numerics.key()}))


def shared_design(cfgs: dict[str, Any], floating: dict[str, Any]) -> tuple[Path, str]:
    """The design's cache entry (computed once per key) and the hand config's name."""
    from pipeline.cache import Cache
    from pipeline.dag import load_target
    from pipeline.runner import one_blas_thread

    first = next(iter(cfgs.values()))
    cache = Cache(Path(str(first.cache.dir)).expanduser().resolve())
    key = design_key(cfgs, floating)
    hand_name = f"shared_{key[:12]}"
    with cache.hold(key), cache.lock(key):
        entry, note = cache.load(DESIGN_STAGE, key)
        if note:
            print(note, file=sys.stderr)
        if entry is None:
            node = lambda n: OmegaConf.to_container(n, resolve=True)  # noqa: E731
            tmp = cache.new_tmp(DESIGN_STAGE, key)
            build = load_target(str(first.pipeline.get("shared_design") or ""),
                                "pipeline.shared_design")
            t0 = time.perf_counter()
            with one_blas_thread():  # as every stage computes (pipeline.runner)
                figures = build([{"task": node(c.task), "object": node(c.object),
                                  "floating": floating[t]} for t, c in cfgs.items()],
                                node(first.stage.synthesis), node(first.profile.shared_design),
                                int(first.seed), tmp,
                                log=lambda m: print(f"  [shared_design] {m}", flush=True))
            final = cache.entry_dir(DESIGN_STAGE, key)
            conf = tmp / "conf" / "hand"
            conf.mkdir(parents=True)
            (conf / f"{hand_name}.yaml").write_text(
                "# the hand designed for " + ", ".join(cfgs) + "\n"
                + OmegaConf.to_yaml(OmegaConf.create({
                    "name": hand_name, "kind": "shared", "stage": "shared_hand",
                    "design": str(final)})))
            (tmp / "metrics.json").write_text(json.dumps(
                {**figures, "seconds": time.perf_counter() - t0, "status": "ok"}) + "\n")
            entry = cache.commit(tmp, DESIGN_STAGE, key)
            print(f"shared_design   computed {time.perf_counter() - t0:9.2f} s  joints "
                  f"{figures['joints_per_finger']}", flush=True)
        else:
            print(f"shared_design   cached   joints "
                  f"{json.loads((entry.path / 'design.json').read_text())['joints_per_finger']}",
                  flush=True)
    return entry.path, hand_name


def row(task: str, single: Any, shared: Any) -> dict[str, Any]:
    def joints(run: Any, stage: str) -> list[int] | None:
        s = run.stages.get(stage)
        if s is None or not s.metrics:
            return None
        n = int(s.metrics.get("fingers", 0))
        return [int(s.metrics[f"joints_finger{i}"]) for i in range(n)
                if f"joints_finger{i}" in s.metrics] or None

    wh, sim = shared.stages.get("whole_hand"), shared.stages.get("simulate")
    failed = [n for n, s in shared.stages.items() if s.state == "failed"]
    reason = f"{failed[0]}: {shared.stages[failed[0]].reason}" if failed else ""
    if not reason and sim is not None and sim.ok and not sim.metrics.get("success"):
        reason = f"simulate: {sim.metrics.get('cause')}"
    return {"task": task, "joints_single": joints(single, "synthesis"),
            "joints_shared": joints(shared, "shared_hand"),
            "whole_hand_valid": bool(wh is not None and wh.ok),
            "simulated_success": (bool(sim.metrics.get("success")) if sim is not None
                                  and sim.ok else None),
            "reason": reason, "run": str(shared.path), "single_run": str(single.path)}


def main(argv: Sequence[str]) -> int:
    from pipeline import api
    from pipeline.cache import Entry

    try:
        name, tasks, overrides = parse(argv)
        if not tasks:
            raise ConfigError("multitask", "a list of tasks [a,b,...] or a named set")
        cfgs = check(tasks, overrides)
    except ConfigError as exc:
        print(exc.line(), file=sys.stderr)
        return 2
    floating = {}
    for t in tasks:
        run = api.run([*overrides, f"task={t}", "until=floating"], quiet=False)
        f = run.stages.get("floating")
        if f is None or not f.ok:
            print(f"{t}: no floating plan ({f.reason if f else 'not run'}); no shared hand",
                  file=sys.stderr)
            return 1
        floating[t] = Entry("floating", f.path.name, f.path)
    try:
        where, hand_name = shared_design(cfgs, floating)
    except ValueError as exc:
        print(f"shared design: {exc}", file=sys.stderr)
        return 1
    search = f"hydra.searchpath=[file://{where / 'conf'}]"
    rows = []
    for t in tasks:
        shared = api.run([*overrides, f"task={t}", search, f"hand={hand_name}"], quiet=False)
        single = api.run([*overrides, f"task={t}", "until=synthesis"], quiet=False)
        rows.append(row(t, single, shared))
    first = next(iter(cfgs.values()))
    out = (Path(str(first.paths.outputs)).resolve() / "multitask"
           / f"{name}_{time.strftime('%Y-%m-%d_%H-%M-%S')}")
    out.mkdir(parents=True, exist_ok=True)
    design = json.loads((where / "design.json").read_text())
    doc = {"set": name, "tasks": tasks, "overrides": overrides, "design": str(where),
           "joints_shared": design["joints_per_finger"], "rows": rows}
    (out / "multitask.json").write_text(json.dumps(doc, indent=2) + "\n")
    from pipeline.report.render import write_page

    page = write_page(out / "multitask.html", "multitask.html.j2",
                      title=f"one hand for {', '.join(tasks)}", **doc)
    print(f"\n{'task':<24} {'single-task joints':>20} {'shared joints':>16} "
          f"{'whole_hand':>10} {'simulated':>9}")
    for r in rows:
        print(f"{r['task']:<24} {str(r['joints_single']):>20} {str(r['joints_shared']):>16} "
              f"{'valid' if r['whole_hand_valid'] else 'invalid':>10} "
              f"{str(r['simulated_success']):>9}  {r['reason']}")
    print(f"multitask page: {page}", flush=True)
    return 0 if all(r["whole_hand_valid"] for r in rows) else 1
