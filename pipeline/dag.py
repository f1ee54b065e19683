"""The stage graph, declared in ``conf/pipeline/*.yaml``: order, selection, callables."""
from __future__ import annotations

import importlib
import importlib.util
import re
import os
from dataclasses import dataclass
from graphlib import CycleError, TopologicalSorter
from typing import Callable, Mapping, Sequence

from pipeline.errors import ConfigError

#: packages whose callables a DAG may name. The config cannot widen this (a shared config
#: must not be able to run arbitrary code); the environment of the process can, which is how
#: the test suite adds its fixture stages.
ALLOWED_ENV = "PIPELINE_STAGE_PACKAGES"


def allowed_packages() -> tuple[str, ...]:
    extra = [p.strip() for p in os.environ.get(ALLOWED_ENV, "").split(",") if p.strip()]
    return ("stages", *extra)


@dataclass(frozen=True)
class Stage:
    name: str
    target: str
    needs: tuple[str, ...]
    reads: tuple[str, ...]
    summary: tuple[str, ...]
    #: stages read where they have an entry (run first, but not required)
    uses: tuple[str, ...] = ()

    @property
    def upstream(self) -> tuple[str, ...]:
        """Every stage this one runs after: what it needs, then what it uses."""
        return self.needs + tuple(u for u in self.uses if u not in self.needs)

    @property
    def module(self) -> str:
        return self.target.rsplit(".", 1)[0]

    def load(self) -> Callable:
        """Import the stage callable (only when it has to run)."""
        mod, _, attr = self.target.rpartition(".")
        return getattr(importlib.import_module(mod), attr)


def check_target(target: str, key: str) -> None:
    if not isinstance(target, str) or "." not in target:
        raise ConfigError(key, "a dotted path module.function", target)
    root = target.split(".", 1)[0]
    if not any(target == p or target.startswith(p + ".") for p in allowed_packages()):
        raise ConfigError(key, "must resolve inside the package(s) " +
                          ", ".join(allowed_packages()), target)
    if root.startswith("_") or ".." in target:
        raise ConfigError(key, "a dotted path module.function", target)
    module = target.rpartition(".")[0]
    try:
        # finds the module without running it (its parent packages are the project's own)
        found = importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        found = False
    if not found:
        raise ConfigError(key, f"no module {module!r} (a dotted path module.function inside "
                          + ", ".join(allowed_packages()) + ")", target)


def load_target(target: str, key: str) -> Callable:
    """The callable a config names at ``key`` (a dotted path inside the allowed packages),
    checked before it is imported."""
    check_target(target, key)
    mod, _, attr = str(target).rpartition(".")
    return getattr(importlib.import_module(mod), attr)


class Dag:
    def __init__(self, stages: Mapping[str, Stage]) -> None:
        self.stages = dict(stages)
        try:
            self.order = tuple(TopologicalSorter(
                {n: s.upstream for n, s in self.stages.items()}).static_order())
        except CycleError as exc:
            raise ConfigError("pipeline.stages", "the stage graph must have no cycle: "
                              + " -> ".join(exc.args[1])) from None

    @classmethod
    def from_config(cls, spec: Mapping) -> "Dag":
        stages = {}
        for name, s in (spec or {}).items():
            if not s.get("enabled", True):
                continue
            key = f"pipeline.stages.{name}"
            if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]{0,63}", str(name)):
                # a stage's name is a folder of the cache
                raise ConfigError(key, "a stage name is 1-64 letters, digits and _, starting "
                                  "with a letter", name)
            check_target(s.get("_target_"), f"{key}._target_")
            stages[name] = Stage(name, s["_target_"], tuple(s.get("needs") or ()),
                                 tuple(s.get("reads") or ()), tuple(s.get("summary") or ()),
                                 tuple(s.get("uses") or ()))
        for name, s in stages.items():
            for field_name, names in (("needs", s.needs), ("uses", s.uses)):
                for need in names:
                    if need not in stages:
                        raise ConfigError(f"pipeline.stages.{name}.{field_name}",
                                          "allowed: " + ", ".join(stages), need)
        if not stages:
            raise ConfigError("pipeline.stages", "the DAG declares no stage")
        return cls(stages)

    def ancestors(self, name: str) -> set[str]:
        seen: set[str] = set()
        todo = [name]
        while todo:
            for need in self.stages[todo.pop()].upstream:
                if need not in seen:
                    seen.add(need)
                    todo.append(need)
        return seen

    def select(self, stages: Sequence[str] = (), until: str | None = None) -> list[str]:
        """The stages to run, in order: the targets and everything they need."""
        names = list(self.stages)
        for i, s in enumerate(stages):
            if s not in self.stages:
                raise ConfigError(f"stages[{i}]", "allowed: " + ", ".join(names), s)
        if until is not None and until not in self.stages:
            raise ConfigError("until", "allowed: " + ", ".join(names), until)
        targets = list(stages) + ([until] if until else [])
        if not targets:
            return list(self.order)
        keep = set(targets)
        for t in targets:
            keep |= self.ancestors(t)
        return [n for n in self.order if n in keep]

    def check_force(self, force: Sequence[str]) -> set[str]:
        if "all" in force:
            return set(self.stages)
        for i, s in enumerate(force):
            if s not in self.stages:
                raise ConfigError(f"force[{i}]", "allowed: all, " + ", ".join(self.stages), s)
        return set(force)
