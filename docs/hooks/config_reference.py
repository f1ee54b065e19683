"""MkDocs hook: the configuration reference (``reference/config.md``) generated from the
schemas the checks use (``pipeline.schema.Config`` for the engine's nodes,
``stages.params`` for ``stage``, ``profile`` and ``robustness``), so that the page cannot
say other than what a run enforces. Each node is a table: key, type, default, what is
allowed (the fields' check metadata) and the ``#:`` comment above the field."""
from __future__ import annotations

import dataclasses
import inspect
import re
import typing
from typing import Any

MARKER = "<!-- generated: config reference -->"


def _comments(cls: type) -> dict[str, str]:
    """``#:`` comments above each field in the class's source."""
    try:
        lines = inspect.getsource(cls).splitlines()
    except (OSError, TypeError):
        return {}
    out, pending = {}, []
    for line in lines:
        s = line.strip()
        if s.startswith("#:"):
            pending.append(s[2:].strip())
            continue
        m = re.match(r"([A-Za-z_][A-Za-z0-9_]*)\s*:", s)
        if m and pending:
            out[m.group(1)] = " ".join(pending)
        if not s.startswith("#"):
            pending = []
    return out


def _type(tp: Any) -> str:
    text = getattr(tp, "__name__", None) if isinstance(tp, type) else None
    text = text or str(tp).replace("typing.", "")
    return text.replace("NoneType", "None")


def _default(f: dataclasses.Field) -> str:
    if f.default is not dataclasses.MISSING:
        v = f.default
    elif f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
        v = f.default_factory()  # type: ignore[misc]
    else:
        return "required"
    if dataclasses.is_dataclass(v):
        return "(below)"
    return "required" if v == "???" else f"`{v!r}`"


def _checks(f: dataclasses.Field) -> str:
    meta = {k: v for k, v in f.metadata.items() if not k.endswith("_says") and k != "schema"}
    parts = []
    for k, v in meta.items():
        if k in ("ge", "gt", "le", "lt"):
            parts.append({"ge": "≥", "gt": ">", "le": "≤", "lt": "<"}[k] + f" {v}")
        elif k == "choices":
            parts.append("one of " + ", ".join(f"`{c}`" for c in v))
        elif v is True:
            parts.append(k.replace("_", " "))
        else:
            parts.append(f"{k.replace('_', ' ')} `{v}`")
    return "; ".join(parts)


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def node(cls: type, path: str, level: int = 2, seen: set | None = None) -> list[str]:
    """Markdown for the dataclass ``cls`` at the dotted ``path``, then its nested nodes."""
    seen = set() if seen is None else seen
    hints = typing.get_type_hints(cls)
    notes = _comments(cls)
    doc = inspect.getdoc(cls) if cls.__doc__ and not cls.__doc__.startswith(cls.__name__ + "(") \
        else ""
    lines = [f"{'#' * level} `{path}`", ""]
    if doc:
        lines += [doc, ""]
    lines += ["| key | type | default | allowed | what it is |", "|---|---|---|---|---|"]
    nested = []
    for f in dataclasses.fields(cls):
        tp = hints.get(f.name)
        inner = f.metadata.get("schema")
        args = [a for a in typing.get_args(tp) if a is not type(None)] if tp else []
        if inner is None:
            inner = next((a for a in [tp, *args] if dataclasses.is_dataclass(a)), None)
        lines.append(f"| `{f.name}` | {_cell(_type(tp))} | {_cell(_default(f))} | "
                     f"{_cell(_checks(f))} | {_cell(notes.get(f.name, ''))} |")
        if inner is not None and inner not in seen:
            nested.append((inner, f"{path}.{f.name}"))
    lines.append("")
    for inner, sub in nested:
        seen.add(inner)
        lines += node(inner, sub, min(level + 1, 4), seen)
    return lines


def reference() -> str:
    from pipeline import schema
    from stages import params

    out = []
    roots = [(schema.Config, "")]
    for cls, _ in roots:
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            inner = hints.get(f.name)
            args = [a for a in typing.get_args(inner) if a is not type(None)]
            inner = next((a for a in [inner, *args] if dataclasses.is_dataclass(a)), None)
            if inner is not None:
                out += node(inner, f.name)
    out += node(params.StageParams, "stage")
    out += node(params.ProfileParams, "profile")
    out += node(params.RobustnessParams, "robustness")
    return "\n".join(out)


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    if MARKER in markdown:
        return markdown.replace(MARKER, reference())
    return markdown
