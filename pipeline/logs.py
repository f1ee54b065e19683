"""Where the pipeline's lines go: everything the engine and the stages report (stage lines,
solver progress, warnings) is a :mod:`logging` record of the ``pipeline``, ``stages`` or
``hydra_plugins`` loggers, so that whoever runs it decides where it lands: the terminal for
a command-line run, Hydra's job log in a multirun, a string for the regression, nowhere for a
quiet API call."""
from __future__ import annotations

import io
import logging
import sys
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

#: the loggers of the project's own code
NAMES = ("pipeline", "stages", "hydra_plugins")
#: a record at this level or above goes to stderr, with its level name
_WARNING = logging.WARNING


class _Stream(logging.StreamHandler):
    """A handler writing to the stream ``sys.stdout``/``sys.stderr`` is *now* (so that a
    caller's ``redirect_stdout`` still captures the lines, as it captured prints)."""

    def __init__(self, name: str) -> None:
        super().__init__()
        self._name = name

    @property  # type: ignore[override]
    def stream(self):  # noqa: D401 - logging's own attribute
        return getattr(sys, self._name)

    @stream.setter
    def stream(self, value) -> None:  # logging sets it in __init__; the property wins
        pass


class _Below(logging.Filter):
    def __init__(self, level: int) -> None:
        super().__init__()
        self.level = level

    def filter(self, record: logging.LogRecord) -> bool:
        return record.levelno < self.level


def _handlers() -> list[logging.Handler]:
    out = _Stream("stdout")
    out.addFilter(_Below(_WARNING))
    out.setFormatter(logging.Formatter("%(message)s"))
    err = _Stream("stderr")
    err.setLevel(_WARNING)
    err.setFormatter(logging.Formatter("%(levelname)s: %(message)s"))
    return [out, err]


def _attach(handlers: list[logging.Handler], level: int) -> list[tuple[logging.Logger, int,
                                                                        bool]]:
    saved = []
    for name in NAMES:
        lg = logging.getLogger(name)
        saved.append((lg, lg.level, lg.propagate))
        lg.setLevel(level)
        for h in handlers:
            lg.addHandler(h)
    return saved


def _detach(handlers: list[logging.Handler], saved: list) -> None:
    for lg, level, propagate in saved:
        for h in handlers:
            lg.removeHandler(h)
        lg.setLevel(level)
        lg.propagate = propagate


def console(level: int = logging.INFO) -> None:
    """A command-line run: information on stdout as bare lines, warnings and errors on stderr;
    Python warnings are logged too. The project's loggers do not propagate further, so a
    root handler someone else installed does not print each line twice."""
    logging.captureWarnings(True)
    if any(getattr(h, "console", False) for h in logging.getLogger(NAMES[0]).handlers):
        return  # already set up (the command line's entry called again in one process)
    handlers = _handlers()
    for h in handlers:
        h.console = True  # type: ignore[attr-defined]
    for lg, _, _ in _attach(handlers, level):
        lg.propagate = False
    warnings_logger = logging.getLogger("py.warnings")
    for h in handlers:
        warnings_logger.addHandler(h)
    warnings_logger.propagate = False


@contextmanager
def shown(level: int = logging.INFO) -> Iterator[None]:
    """The project's lines on stdout/stderr for the duration (an API call that is not quiet),
    unless the caller has given the project's loggers handlers of its own. They do not
    propagate meanwhile, so a root handler does not print each line a second time."""
    if any(logging.getLogger(n).handlers for n in NAMES):
        yield
        return
    handlers = _handlers()
    saved = _attach(handlers, level)
    for lg, _, _ in saved:
        lg.propagate = False
    try:
        yield
    finally:
        _detach(handlers, saved)


@contextmanager
def captured(level: int = logging.INFO) -> Iterator[io.StringIO]:
    """The project's lines of the duration, as text (a regression task's log)."""
    buf = io.StringIO()
    handler = logging.StreamHandler(buf)
    handler.setFormatter(logging.Formatter("%(message)s"))
    saved = _attach([handler], level)
    try:
        yield buf
    finally:
        _detach([handler], saved)


@contextmanager
def to_file(path: Path, level: int = logging.INFO) -> Iterator[None]:
    """The project's lines of the duration also written to ``path`` (a multirun job's log in
    its job folder), with times and levels."""
    handler = logging.FileHandler(path, encoding="utf-8")
    handler.setFormatter(logging.Formatter("[%(asctime)s][%(name)s][%(levelname)s] %(message)s"))
    saved = _attach([handler], level)
    try:
        yield
    finally:
        _detach([handler], saved)
        handler.close()
