"""Errors the engine reports to the user in one line."""
from __future__ import annotations


class ConfigError(Exception):
    """Bad input: names the config key and what is allowed.

    Raised before any computation; the entry point turns it into one line on stderr and exit
    code 2, with nothing written.
    """

    def __init__(self, key: str, allowed: str, got: object = None) -> None:
        self.key = key
        self.allowed = allowed
        self.got = got
        super().__init__(self.line())

    def line(self) -> str:
        got = "" if self.got is None else f" (got {self.got!r})"
        return f"config error: {self.key}: {self.allowed}{got}"


class StageFailed(Exception):
    """A stage ran but did not produce a valid result (a failed solve, an unreachable goal).

    ``metrics`` is recorded in the run; the entry is kept in the run directory for inspection
    and never cached as a result.
    """

    def __init__(self, reason: str, metrics: dict | None = None) -> None:
        self.reason = reason
        self.metrics = dict(metrics or {})
        super().__init__(reason)
