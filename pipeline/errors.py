"""Errors the engine reports to the user in one line."""
from __future__ import annotations

from typing import Any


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

    def __reduce__(self) -> tuple[Any, ...]:
        # multirun jobs raise this on Dask workers: it must survive pickling with its reason
        return (type(self), (self.key, self.allowed, self.got))

    def line(self) -> str:
        got = "" if self.got is None else f" (got {self.got!r})"
        return f"config error: {self.key}: {self.allowed}{got}"

    @classmethod
    def from_line(cls, line: str) -> "ConfigError":
        """The error a one-line message (``config error: <key>: <what>``) describes."""
        body = line.removeprefix("config error: ")
        key, sep, rest = body.partition(": ")
        return cls(key, rest) if sep and " " not in key else cls("config", body)


class OutputError(Exception):
    """A file or directory the run must write cannot be written (missing, not a directory,
    read-only, no space left). The entry point prints one line naming the path, exit 1."""

    def __init__(self, path: str, problem: str) -> None:
        self.path = str(path)
        self.problem = problem
        super().__init__(self.line())

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.path, self.problem))

    def line(self) -> str:
        return f"output error: {self.path}: {self.problem}"

    @classmethod
    def from_os(cls, exc: OSError, fallback: str = "") -> "OutputError":
        import errno

        path = exc.filename or fallback
        reasons = {errno.ENOSPC: "no space left on device", errno.EROFS: "read-only file system",
                   errno.ENOTDIR: "not a directory (a file is in the way)",
                   errno.ENOENT: "does not exist and cannot be created",
                   errno.EACCES: "permission denied", errno.EPERM: "operation not permitted",
                   errno.EEXIST: "exists and is not a directory",
                   errno.ENAMETOOLONG: "name too long", errno.EDQUOT: "disk quota exceeded"}
        return cls(str(path), reasons.get(exc.errno or 0, exc.strerror or str(exc)))


class StageFailed(Exception):
    """A stage ran but did not produce a valid result (a failed solve, an unreachable goal).

    ``metrics`` is recorded in the run; the entry is kept in the run directory for inspection
    and never cached as a result.
    """

    def __init__(self, reason: str, metrics: dict | None = None) -> None:
        self.reason = reason
        self.metrics = dict(metrics or {})
        super().__init__(reason)

    def __reduce__(self) -> tuple[Any, ...]:
        return (type(self), (self.reason, self.metrics))
