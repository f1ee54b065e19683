"""Content digests: the code a stage runs, config nodes, library versions.

The code digest of a stage covers every file of the stage's own package and, transitively,
every module of the same top-level package that those files import (found by reading the
import statements, not by importing), so an edit to shared geometry recomputes the stages
that use it and nothing else.

Reading the import statements means parsing every file, which costs more than the rest of a
cached run; so what a file imports is remembered, per process and, through
:func:`load_memo`/:func:`save_memo`, in the cache folder, against the file's size and
modification time. The digest itself always hashes the files' bytes as they are now.
"""
from __future__ import annotations

import ast
import hashlib
import json
import os
from functools import lru_cache
from importlib import metadata, util
from pathlib import Path
from typing import Any


def canonical_json(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=True,
                      allow_nan=True)


def sha256(data: bytes | str) -> str:
    if isinstance(data, str):
        data = data.encode()
    return hashlib.sha256(data).hexdigest()


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


@lru_cache(maxsize=None)
def _root_dir(top: str) -> Path:
    spec = util.find_spec(top)
    if spec is None or not spec.submodule_search_locations:
        raise ImportError(f"package {top!r} not found")
    return Path(list(spec.submodule_search_locations)[0])


@lru_cache(maxsize=None)
def _module_file(name: str) -> Path | None:
    top, _, rest = name.partition(".")
    base = _root_dir(top).joinpath(*rest.split(".")) if rest else _root_dir(top)
    if base.is_dir() and (base / "__init__.py").is_file():
        return base / "__init__.py"
    if base.with_suffix(".py").is_file():
        return base.with_suffix(".py")
    return None


def _package_of(path: Path, top: str) -> str:
    rel = path.relative_to(_root_dir(top).parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


#: what each file imports, by path: [size, mtime_ns, sorted module names]
_MEMO: dict[str, list] = {}
#: whether _MEMO holds entries that its file on disk does not
_memo_changed = False
#: the memo's format: a file in another format is ignored
MEMO_VERSION = 1


def load_memo(path: Path) -> None:
    """Add the import memo kept at ``path`` to this process's; an unreadable or foreign file
    adds nothing (every file is then parsed, as without one)."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return
    if isinstance(data, dict) and data.get("version") == MEMO_VERSION \
            and isinstance(data.get("files"), dict):
        for k, v in data["files"].items():
            _MEMO.setdefault(k, v)


def save_memo(path: Path) -> None:
    """Write this process's import memo to ``path`` (atomically, by a rename) if it learnt
    anything the file lacks; a memo that cannot be written is skipped: it only saves time."""
    global _memo_changed
    if not _memo_changed:
        return
    path = Path(path)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_text(json.dumps({"version": MEMO_VERSION, "files": _MEMO}, sort_keys=True))
        os.replace(tmp, path)
        _memo_changed = False
    except OSError:
        tmp.unlink(missing_ok=True)


def _imports(path: Path, top: str) -> frozenset[str]:
    """Module names inside ``top`` that the file imports (absolute and relative), from the
    memo where the file's size and modification time are those it was parsed at."""
    global _memo_changed
    st = path.stat()
    stamp = [st.st_size, st.st_mtime_ns]
    known = _MEMO.get(str(path))
    if known is not None and known[:2] == stamp:
        return frozenset(known[2])
    found = _parse_imports(path, top)
    _MEMO[str(path)] = [*stamp, sorted(found)]
    _memo_changed = True
    return found


def _parse_imports(path: Path, top: str) -> frozenset[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    mod = _package_of(path, top)
    is_pkg = path.name == "__init__.py"
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = mod.split(".")
                if not is_pkg:
                    parts = parts[:-1]
                parts = parts[: len(parts) - (node.level - 1)]
                base = ".".join(parts + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            found.add(base)
            found.update(f"{base}.{a.name}" for a in node.names)
    return frozenset(n for n in found if n == top or n.startswith(top + "."))


@lru_cache(maxsize=None)
def code_files(module: str) -> tuple[Path, ...]:
    """The files a stage module depends on: its package, and what they import, transitively."""
    top = module.split(".", 1)[0]
    first = _module_file(module)
    if first is None:
        raise ImportError(f"module {module!r} not found")
    # the stage's own package: every file in it
    pkg_dir = first.parent
    todo = sorted(pkg_dir.rglob("*.py")) if pkg_dir != _root_dir(top) else [first]
    seen: set[Path] = set()
    while todo:
        path = todo.pop()
        if path in seen:
            continue
        seen.add(path)
        for name in _imports(path, top):
            # a package's __init__ is part of importing any of its modules
            parts = name.split(".")
            for i in range(1, len(parts) + 1):
                f = _module_file(".".join(parts[:i]))
                if f is not None and f not in seen:
                    todo.append(f)
    return tuple(sorted(seen))


@lru_cache(maxsize=None)
def code_digest(module: str) -> str:
    files = code_files(module)
    top_parent = _root_dir(module.split(".", 1)[0]).parent
    h = hashlib.sha256()
    for f in files:
        h.update(str(f.relative_to(top_parent)).encode() + b"\0")
        h.update(f.read_bytes() + b"\0")
    return h.hexdigest()


def _major(version: str) -> str:
    """Major version; for 0.x releases the minor too (where semver puts breaking changes)."""
    parts = version.split(".")
    return ".".join(parts[:2]) if parts[0] == "0" and len(parts) > 1 else parts[0]


@lru_cache(maxsize=None)
def library_versions(names: tuple[str, ...]) -> dict[str, str]:
    out = {}
    for n in names:
        try:
            out[n] = metadata.version(n)
        except metadata.PackageNotFoundError:
            out[n] = "absent"
    return out


def library_majors(names: tuple[str, ...]) -> dict[str, str]:
    return {n: (_major(v) if v != "absent" else v) for n, v in library_versions(names).items()}


def file_digests(cls: type, value: Any, key: str = "") -> dict[str, str]:
    """The sha256 of every file the config names through a schema field marked ``file``
    (an object's mesh), by dotted key: a file's contents, not only its name, decide what is
    computed from it. Fields of nested dataclasses are followed; a file that cannot be read
    digests as its error, so the key still changes when the file does."""
    import dataclasses
    import typing

    from pipeline.paths import resolve_file

    out: dict[str, str] = {}
    if not (dataclasses.is_dataclass(cls) and isinstance(value, dict)):
        return out
    hints = _type_hints(cls)
    for f in dataclasses.fields(cls):
        if f.name not in value:
            continue
        sub = f"{key}.{f.name}" if key else f.name
        item = value[f.name]
        if f.metadata.get("file") and isinstance(item, str):
            path = resolve_file(item)
            try:
                out[sub] = file_sha256(path) if path is not None else "missing"
            except OSError as exc:
                out[sub] = f"unreadable: {exc.strerror}"
            continue
        tp = hints.get(f.name)
        args = [a for a in typing.get_args(tp) if a is not type(None)] if tp else []
        inner = args[0] if typing.get_origin(tp) is typing.Union and len(args) == 1 else tp
        if dataclasses.is_dataclass(inner):
            out.update(file_digests(inner, item, sub))
    return out


@lru_cache(maxsize=None)
def _type_hints(cls: type) -> dict[str, Any]:
    import typing

    return typing.get_type_hints(cls)
