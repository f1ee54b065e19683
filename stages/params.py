"""Checks of the stages' choice-valued parameters before any computation (named in the DAG's
validators), so that a misspelt option is one line naming the key, not a failed stage."""
from __future__ import annotations

from omegaconf import DictConfig

from pipeline.errors import ConfigError

#: (stage, parameter) -> the values allowed
CHOICES: dict[tuple[str, str], tuple[str, ...]] = {
    ("synthesis", "on_short"): ("continue", "fail"),
    ("grasp_quality", "cone"): ("exact", "pyramid"),
}


def check_choices(cfg: DictConfig) -> None:
    stage = cfg.get("stage") or {}
    for (name, key), allowed in CHOICES.items():
        node = stage.get(name)
        if node is None or key not in node:
            continue
        value = node[key]
        if str(value) not in allowed:
            raise ConfigError(f"stage.{name}.{key}", "allowed: " + ", ".join(allowed), value)
