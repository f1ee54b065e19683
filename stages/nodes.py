"""What a stage reads of its config: the task, the object and its own ``stage`` and
``profile`` nodes, resolved to plain containers (a module of its own, so that a stage's code
digest covers nothing else)."""
from __future__ import annotations

from typing import Any

from omegaconf import OmegaConf


def stage_nodes(ctx: Any, name: str) -> tuple[dict, dict, dict, dict]:
    """(task, object, stage.<name>, profile.<name>) of the stage's config."""
    cfg = ctx.cfg
    return tuple(OmegaConf.to_container(node, resolve=True)  # type: ignore[return-value]
                 for node in (cfg.task, cfg.object, cfg.stage[name], cfg.profile[name]))
