"""Progress over long work: a rich bar on a terminal, log lines elsewhere (a job log, CI,
a pipe), so that a run is never silent for long wherever it runs."""
from __future__ import annotations

import sys
from contextlib import contextmanager
from typing import Any, Callable, Iterator, Mapping


@contextmanager
def counter(label: str, total: int, enabled: bool = True,
            log: Callable[[str], None] | None = None) -> Iterator[Callable[[str], None]]:
    """Yields ``advance(note="")``; draws a bar when stderr is a terminal, else logs a line
    per step through ``log``."""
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


def _top(costs: Mapping[str, float], n: int = 3) -> str:
    return " ".join(f"{k}={v:.1e}" for k, v in sorted(costs.items(), key=lambda kv: -kv[1])[:n])


class Iterations:
    """Progress of an iterative solve in labelled phases (a continuation's steps), fed by the
    solver's callback ``update(label, it, total, cost, costs)``.

    With ``bar`` (a terminal) a transient rich bar per phase shows the iteration, the cost and
    its three largest terms. Without, a line goes to ``log`` every ``every`` iterations of a
    phase and when it ends (its iterations, its final cost and largest terms)."""

    def __init__(self, log: Callable[[str], None], bar: bool, every: int = 50) -> None:
        self.log = log
        self.every = max(1, int(every))
        self.bar: Any = None
        self.want_bar = bar
        self.task: Any = None
        self.label: str | None = None
        self.last: tuple[int, int, float, Mapping[str, float]] | None = None

    def update(self, label: str, it: int, total: int, cost: float,
               costs: Mapping[str, float]) -> None:
        if label != self.label:
            self._end()
            self.label = label
            if self.want_bar:
                if self.bar is None:
                    from rich.progress import Progress

                    self.bar = Progress(transient=True)
                    self.bar.start()
                self.task = self.bar.add_task(label, total=total)
        self.last = (it, total, cost, costs)
        if self.bar is not None:
            self.bar.update(self.task, completed=it,
                            description=f"{label} it {it} cost {cost:.3e} {_top(costs)}")
        elif it > 0 and it % self.every == 0 and it < total:
            self.log(f"{label}: iteration {it}/{total}, cost {cost:.3e} ({_top(costs)})")

    def _end(self) -> None:
        if self.label is not None and self.last is not None and self.bar is None:
            it, total, cost, costs = self.last
            self.log(f"{self.label}: done after {it} of {total} iterations, cost {cost:.3e} "
                     f"({_top(costs)})")
        self.last = None

    def close(self) -> None:
        self._end()
        self.label = None
        if self.bar is not None:
            self.bar.stop()
            self.bar = None
