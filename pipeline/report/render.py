"""The templates (shipped beside this module) and the one way a page is written."""
from __future__ import annotations

import math
import os
from functools import lru_cache
from pathlib import Path
from typing import Any

import jinja2

TEMPLATES = Path(__file__).resolve().parent / "templates"


def fmt(value: Any) -> str:
    """A metric as a person reads it: 4 significant digits, booleans and text as they are."""
    if isinstance(value, bool) or value is None:
        return "—" if value is None else str(value).lower()
    if isinstance(value, float):
        return f"{value:.4g}" if math.isfinite(value) else str(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(fmt(v) for v in value) + "]"
    return str(value)


def sortkey(value: Any) -> str:
    """A cell's numeric sort value for the page's script ("" for none)."""
    if isinstance(value, bool):
        return str(int(value))
    if isinstance(value, (int, float)) and math.isfinite(value):
        return repr(value)
    return ""


@lru_cache(maxsize=4)
def environment(compiled: str | None = None) -> jinja2.Environment:
    """The templates' environment; ``compiled``: a folder where the compiled templates are
    kept between processes (Jinja's bytecode cache, checked against each template's
    modification time), so that a run does not compile its page's template again."""
    cache = jinja2.FileSystemBytecodeCache(compiled) if compiled else None
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(str(TEMPLATES)),
                             autoescape=True, undefined=jinja2.StrictUndefined,
                             trim_blocks=True, lstrip_blocks=True, bytecode_cache=cache)
    env.filters["fmt"] = fmt
    env.filters["sortkey"] = sortkey
    return env


def write_page(path: Path, template: str, compiled: Path | None = None,
               **context: Any) -> Path:
    """Rendered to a temporary file and renamed: a reader never sees half a page.
    ``compiled``: see :func:`environment` (a folder that cannot be made is not used)."""
    folder = None
    if compiled is not None:
        try:
            Path(compiled).mkdir(parents=True, exist_ok=True)
            folder = str(compiled)
        except OSError:
            pass
    html = environment(folder).get_template(template).render(**context)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(html, encoding="utf-8")
    os.replace(tmp, path)
    return path
