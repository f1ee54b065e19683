"""What a stage reads of its config: the task, the object and its own ``stage`` and
``profile`` nodes, resolved to plain containers (a module of its own, so that a stage's code
digest covers nothing else)."""
from __future__ import annotations

import json
from typing import Any

from omegaconf import OmegaConf


def stage_nodes(ctx: Any, name: str) -> tuple[dict, dict, dict, dict]:
    """(task, object, stage.<name>, profile.<name>) of the stage's config; where the stage
    has the contacts stage upstream, the task's contacts and palm placement (``task.base``) are
    the ones it chose or kept."""
    cfg = ctx.cfg
    task, obj, params, budget = (OmegaConf.to_container(node, resolve=True)
                                 for node in (cfg.task, cfg.object, cfg.stage[name],
                                              cfg.profile[name]))
    if "contacts" in ctx.inputs:
        entry = ctx.inputs["contacts"]
        task["contacts"] = entry.arrays()["contacts"].tolist()
        placed = entry.file("base.json")
        if placed.is_file():  # the palm placement the contacts stage chose (or kept)
            task["base"] = json.loads(placed.read_text())["base"]
    return task, obj, params, budget  # type: ignore[return-value]
