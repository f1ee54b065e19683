"""Checks of the ``hand`` config node before any computation (named in the DAG's
validators): a reference hand must build."""
from __future__ import annotations

from omegaconf import DictConfig, OmegaConf

from pipeline.errors import ConfigError


def check_hand(cfg: DictConfig) -> None:
    hand = OmegaConf.to_container(cfg.hand, resolve=True) if cfg.get("hand") else {}
    kind = hand.get("kind", "designed")
    if kind not in ("designed", "reference"):
        raise ConfigError("hand.kind", "allowed: designed, reference", kind)
    if kind != "reference":
        return
    from stages.hands.reference import load

    try:
        load(hand)
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError("hand", f"the reference hand does not build: {exc}",
                          hand.get("name")) from None
