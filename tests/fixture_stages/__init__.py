"""Test-only stages for the engine tests (never part of the product).

a -> b -> c, each reading one value under ``stage.``; every computation appends a line to the
file named by FIXTURE_LOG, so tests count computations across processes. FIXTURE_SLEEP=<stage>
makes that stage write half an artifact, touch FIXTURE_MARK and sleep (to be killed);
FIXTURE_DELAY=<stage> makes it take two seconds (to overlap two processes). FIXTURE_WAIT=<stage>
makes that stage touch FIXTURE_MARK and wait for the file FIXTURE_GO before it reads its inputs
(to act on the cache while it computes). FIXTURE_DIE=<stage> makes the process computing
that stage kill itself the first time (while the file FIXTURE_DIE_MARK does not exist yet),
as a lost Dask worker would. ``stage.fail`` names a stage that fails, ``stage.short`` one whose
result is usable but short of its bar.
"""
from __future__ import annotations

import os
import signal
import time
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.errors import StageFailed


def _note(name: str) -> None:
    log = os.environ.get("FIXTURE_LOG")
    if log:
        with open(log, "a") as fh:
            fh.write(f"computed {name} pid={os.getpid()}\n")


def _wait_for_go() -> None:
    Path(os.environ["FIXTURE_MARK"]).write_text("waiting")
    go = Path(os.environ["FIXTURE_GO"])
    deadline = time.time() + 60
    while not go.exists() and time.time() < deadline:
        time.sleep(0.02)


def _stage(name: str, ctx: Any) -> dict:
    _note(name)
    if os.environ.get("FIXTURE_WAIT") == name:
        _wait_for_go()
    if os.environ.get("FIXTURE_DIE") == name:
        mark = Path(os.environ["FIXTURE_DIE_MARK"])
        try:
            fd = os.open(mark, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            pass
        else:
            os.close(fd)
            os.kill(os.getpid(), signal.SIGKILL)
    value = float(ctx.cfg.stage[name])
    upstream = sum(float(e.arrays()["value"]) for e in ctx.inputs.values())
    if os.environ.get("FIXTURE_DELAY") == name:
        time.sleep(2.0)
    if os.environ.get("FIXTURE_SLEEP") == name:
        with open(ctx.path("artifact.npz"), "wb") as fh:
            fh.write(b"PK\x03\x04 half an archive")
        Path(os.environ["FIXTURE_MARK"]).write_text("writing")
        time.sleep(120)
    if ctx.cfg.stage.get("fail") == name:
        raise StageFailed(f"{name} did not converge", {"cost": 1.0})
    ctx.save_arrays(value=np.array(value + upstream))
    (ctx.path(f"{name}.txt")).write_text(f"{name} = {value + upstream}\n")
    if ctx.cfg.stage.get("short") == name:
        return {"value": value + upstream, "status": "short", "reason": f"{name} is short"}
    return {"value": value + upstream}


def stage_a(ctx: Any) -> dict:
    return _stage("a", ctx)


def stage_b(ctx: Any) -> dict:
    return _stage("b", ctx)


def stage_c(ctx: Any) -> dict:
    return _stage("c", ctx)


def bars(config: dict) -> dict:
    """A bar table for the report tests (``pipeline.bars``): a figure against a number from
    the config and against another metric."""
    limit = float((config.get("stage") or {}).get("b", 2.0))
    return {"b": [{"check": "valid", "figure": "value", "op": "<=", "bar": limit},
                  {"check": "valid", "figure": "value", "op": ">=", "bar": "floor"},
                  {"check": "valid", "figure": "not_reported", "op": "<=", "bar": 1.0}]}
