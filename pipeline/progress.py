"""Progress over long work: a rich bar on a terminal, log lines elsewhere."""
from __future__ import annotations

import sys
from contextlib import contextmanager
from typing import Callable, Iterator


@contextmanager
def counter(label: str, total: int, enabled: bool = True,
            log: Callable[[str], None] | None = None) -> Iterator[Callable[[str], None]]:
    """Yields ``advance(note="")``; draws a bar when stderr is a terminal."""
    done = 0
    bar = None
    if enabled and sys.stderr.isatty():
        from rich.progress import Progress

        bar = Progress(transient=False)
        bar.start()
        task = bar.add_task(label, total=total)

    def advance(note: str = "") -> None:
        nonlocal done
        done += 1
        if bar is not None:
            bar.advance(task)
        elif log is not None:
            log(f"{label}: {done}/{total}" + (f" {note}" if note else ""))

    try:
        yield advance
    finally:
        if bar is not None:
            bar.stop()
