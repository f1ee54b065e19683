"""Content-addressed cache of stage entries.

Layout under the cache root::

    CACHEDIR.TAG              marks the folder as this tool's cache (backup tools skip it);
                              ``list`` and ``prune`` refuse a folder without it
    <stage>/<key>/            one entry: artifact.npz, metrics.json, meta.json, stage files,
                              checksums.json (sha256 of every other file)
    .tmp/                     entries being written, ``<key>-<stage>-...`` (renamed into place
                              when complete), and ``trash-*`` (entries being deleted)
    .locks/<key>.lock         compute lock, one per key, so concurrent jobs compute a key once
    .locks/<key>.use          use lock: every run holds it shared on each entry it has loaded
                              or written until the run ends; prune needs it exclusive
    .memo/                    what runs remember to start faster, never a result: which
                              modules each code file imports (imports.json), composed
                              configs by command line (compose/<key>.json) and the report's
                              compiled templates (templates/); safe to delete

An entry appears only by an atomic rename of a complete directory, so a killed writer leaves
nothing under ``<stage>/``. On read every file's checksum is verified; a bad entry is moved
out and recomputed. Run ``python -m pipeline.cache list|prune``.
"""
from __future__ import annotations

import argparse
import fcntl
import os
import re
import shutil
import sys
import time
import uuid
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

from filelock import FileLock, Timeout

from pipeline.artifacts import load_arrays, read_json, write_json
from pipeline.digest import file_sha256

CHECKSUMS = "checksums.json"
#: the Cache Directory Tagging Specification (https://bford.info/cachedir/): the file must
#: begin with this line; the second line says the cache is this tool's
MARKER = "CACHEDIR.TAG"
#: the folder of what runs remember to start faster (see the layout above)
MEMO = ".memo"
SIGNATURE = "Signature: 8a477f597d28d172789f06886806bc55"
TOOL_LINE = "# handdesign stage cache"
MARKER_TEXT = (f"{SIGNATURE}\n{TOOL_LINE}\n"
               "# Entries are recomputed when missing; see python -m pipeline.cache --help.\n")
#: a .tmp directory older than this whose key's compute lock is free was left by a dead writer
TMP_MAX_AGE = 3600.0
_KEY = re.compile(r"[0-9a-f]{64}")


@dataclass
class Entry:
    """A complete stage result on disk."""

    stage: str
    key: str
    path: Path

    @property
    def metrics(self) -> dict:
        return read_json(self.path / "metrics.json")

    @property
    def meta(self) -> dict:
        return read_json(self.path / "meta.json")

    def arrays(self) -> dict:
        return load_arrays(self.path / "artifact.npz")

    def file(self, name: str) -> Path:
        return self.path / name


def _files(root: Path) -> list[Path]:
    return sorted(p for p in root.rglob("*") if p.is_file() and p.name != CHECKSUMS)


def write_checksums(root: Path) -> None:
    write_json(root / CHECKSUMS,
               {str(p.relative_to(root)): file_sha256(p) for p in _files(root)})


def verify(root: Path) -> str | None:
    """None when every file matches its checksum, else what is wrong."""
    try:
        expected = read_json(root / CHECKSUMS)
    except (OSError, ValueError):
        return "no readable checksums.json"
    present = {str(p.relative_to(root)) for p in _files(root)}
    if set(expected) != present:
        return "files differ from checksums.json"
    for rel, digest in expected.items():
        if file_sha256(root / rel) != digest:
            return f"checksum mismatch in {rel}"
    return None


def not_a_cache(root: Path) -> str | None:
    """None when ``root`` carries this tool's cache marker, else why it is not a cache."""
    if not root.exists():
        return "does not exist"
    if not root.is_dir():
        return "is not a directory"
    try:
        lines = (root / MARKER).read_text(errors="replace").splitlines()
    except FileNotFoundError:
        return f"has no {MARKER}"
    except OSError as exc:
        return f"{MARKER} is unreadable ({exc.strerror})"
    if not lines or not lines[0].startswith(SIGNATURE):
        return f"{MARKER} lacks the cachedir signature"
    if TOOL_LINE not in (ln.strip() for ln in lines[1:]):
        return f"{MARKER} belongs to another tool"
    return None


def entry_problem(path: Path) -> str | None:
    """None when ``path`` is a cache entry ``<stage>/<key>/`` (a directory whose meta.json
    names this key and stage), else why it is not one."""
    if path.is_symlink() or not path.is_dir():
        return "not a directory"
    if not _KEY.fullmatch(path.name):
        return "name is not a key"
    try:
        meta = read_json(path / "meta.json")
    except (OSError, ValueError):
        return "no readable meta.json"
    if not isinstance(meta, dict) or meta.get("key") != path.name:
        return "meta.json names another key"
    if meta.get("stage") != path.parent.name:
        return "meta.json names another stage"
    return None


class Hold:
    """A flock on a key's use-lock file; ``close`` (or the end of the process) releases it."""

    def __init__(self, fd: int) -> None:
        self._fd: int | None = fd

    def close(self) -> None:
        fd, self._fd = self._fd, None
        if fd is not None:
            os.close(fd)

    def __enter__(self) -> Hold:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class Cache:
    def __init__(self, root: Path) -> None:
        self.root = Path(root)

    def entry_dir(self, stage: str, key: str) -> Path:
        return self.root / stage / key

    def _mark(self) -> None:
        """Write the marker on first use for writing (so prune later knows the folder)."""
        tag = self.root / MARKER
        if tag.exists():
            return
        self.root.mkdir(parents=True, exist_ok=True)
        part = self.root / f".{MARKER}.{os.getpid()}.{uuid.uuid4().hex[:8]}"
        part.write_text(MARKER_TEXT)
        os.replace(part, tag)  # never a half-written marker, even with concurrent writers

    def _lock_path(self, key: str, suffix: str) -> Path:
        self._mark()
        locks = self.root / ".locks"
        locks.mkdir(parents=True, exist_ok=True)
        return locks / f"{key}{suffix}"

    def lock(self, key: str) -> FileLock:
        """The compute lock of ``key``: held by whoever computes and writes its entry."""
        return FileLock(str(self._lock_path(key, ".lock")))

    def _use_lock(self, key: str, flags: int) -> Hold | None:
        fd = os.open(self._lock_path(key, ".use"), os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, flags)
        except BlockingIOError:
            os.close(fd)
            return None
        except BaseException:
            os.close(fd)
            raise
        return Hold(fd)

    def hold(self, key: str) -> Hold:
        """Mark ``key``'s entry as in use until the returned hold is closed. Take it before
        loading or writing the entry; it waits only while a prune is removing that entry."""
        hold = self._use_lock(key, fcntl.LOCK_SH)
        assert hold is not None  # a blocking flock either succeeds or raises
        return hold

    def try_exclusive(self, key: str) -> Hold | None:
        """The use lock of ``key`` exclusively, or None at once if a run holds it."""
        return self._use_lock(key, fcntl.LOCK_EX | fcntl.LOCK_NB)

    def claim(self, key: str) -> ExitStack | None:
        """Both locks of ``key``, without waiting, for removing its entry; None when a job is
        computing the key or a run is using its entry. Close the result to release them."""
        lock = self.lock(key)
        try:
            lock.acquire(blocking=False)
        except Timeout:
            return None
        held = ExitStack()
        held.callback(lock.release)
        use = self.try_exclusive(key)
        if use is None:
            held.close()
            return None
        held.enter_context(use)
        return held

    def load(self, stage: str, key: str) -> tuple[Entry | None, str | None]:
        """The verified entry, or None and why (absent, or corrupt: then it is removed)."""
        path = self.entry_dir(stage, key)
        if not path.is_dir():
            return None, None
        problem = verify(path)
        if problem is None:
            return Entry(stage, key, path), None
        self._discard(path)
        return None, f"cache entry {stage}/{key[:12]} was corrupt ({problem}); recomputing"

    def _to_trash(self, path: Path) -> Path | None:
        trash = self.root / ".tmp" / f"trash-{uuid.uuid4().hex}"
        trash.parent.mkdir(parents=True, exist_ok=True)
        try:
            os.rename(path, trash)
        except FileNotFoundError:
            return None
        return trash

    def _discard(self, path: Path) -> None:
        trash = self._to_trash(path)
        if trash is not None:
            shutil.rmtree(trash, ignore_errors=True)

    def new_tmp(self, stage: str, key: str) -> Path:
        """A directory to write ``key``'s entry in; the caller holds ``key``'s compute lock
        while it writes, which is how prune tells a live writer's directory from a dead one's
        (hence the full key leads the name)."""
        self._mark()
        tmp = self.root / ".tmp" / f"{key}-{stage}-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        tmp.mkdir(parents=True)
        return tmp

    @staticmethod
    def tmp_key(path: Path) -> str | None:
        """The key whose writer made the .tmp directory ``path``, if it is one."""
        name = path.name
        return name[:64] if _KEY.fullmatch(name[:64]) and name[64:65] == "-" else None

    def commit(self, tmp: Path, stage: str, key: str) -> Entry:
        """Seal ``tmp`` with checksums and rename it into place (atomic on one filesystem)."""
        write_checksums(tmp)
        final = self.entry_dir(stage, key)
        final.parent.mkdir(parents=True, exist_ok=True)
        if final.exists():  # written meanwhile by a process that did not take the lock
            self._discard(final)
        os.rename(tmp, final)
        return Entry(stage, key, final)

    def scan(self) -> tuple[list[Entry], list[tuple[str, str]]]:
        """The entries, and every other item under the stage folders (or beside them) as
        (path relative to the root, why it is not an entry)."""
        entries: list[Entry] = []
        others: list[tuple[str, str]] = []
        if not self.root.is_dir():
            return entries, others
        for stage_dir in sorted(self.root.iterdir()):
            if stage_dir.name.startswith(".") or stage_dir.name == MARKER:
                continue
            if stage_dir.is_symlink() or not stage_dir.is_dir():
                others.append((stage_dir.name, "not a stage folder"))
                continue
            for d in sorted(stage_dir.iterdir()):
                problem = entry_problem(d)
                if problem is None:
                    entries.append(Entry(stage_dir.name, d.name, d))
                else:
                    others.append((f"{stage_dir.name}/{d.name}", problem))
        return entries, others

    def entries(self) -> Iterator[Entry]:
        yield from self.scan()[0]


def _size(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def _cmd_list(cache: Cache) -> int:
    from rich.console import Console
    from rich.table import Table

    table = Table("stage", "key", "task", "status", "seconds", "size", "created")
    entries, others = cache.scan()
    for e in entries:
        try:
            meta, metrics = e.meta, e.metrics
        except (OSError, ValueError):
            meta, metrics = {}, {"status": "unreadable"}
        created = meta.get("created", 0.0)
        table.add_row(e.stage, e.key[:12], str(meta.get("task", "")),
                      str(metrics.get("status", "")), f"{meta.get('seconds', 0.0):.2f}",
                      f"{_size(e.path) / 1024:.0f} KiB",
                      time.strftime("%Y-%m-%d %H:%M", time.localtime(created)))
    Console().print(table)
    for rel, why in others:
        print(f"not a cache entry: {rel} ({why})")
    print(f"{len(entries)} entries in {cache.root}")
    return 0


def _age(e: Entry, now: float) -> float:
    try:
        created = float(e.meta["created"])
    except (OSError, ValueError, KeyError, TypeError):
        created = e.path.stat().st_mtime
    return now - created


def _prune_tmp(cache: Cache, now: float, dry_run: bool) -> list[tuple[str, str]]:
    """Remove what killed writers and interrupted deletions left in .tmp; the rest is
    returned as (path, why it was left)."""
    left: list[tuple[str, str]] = []
    tmp = cache.root / ".tmp"
    if not tmp.is_dir():
        return left
    for d in sorted(tmp.iterdir()):
        rel = f".tmp/{d.name}"
        if d.is_symlink() or not d.is_dir():
            left.append((rel, "not a directory"))
            continue
        if not d.name.startswith("trash-"):  # trash is an entry already out of use
            key = cache.tmp_key(d)
            if key is None:
                left.append((rel, "not a writer's directory"))
                continue
            try:
                if now - d.stat().st_mtime <= TMP_MAX_AGE:
                    continue
            except FileNotFoundError:  # committed meanwhile
                continue
            lock = cache.lock(key)
            try:
                lock.acquire(blocking=False)
            except Timeout:  # its writer is alive, however long it has been writing
                continue
            lock.release()
            print(("would remove " if dry_run else "removing ") + f"{rel} (writer gone)")
        if not dry_run:
            shutil.rmtree(d, ignore_errors=True)
    return left


def _cmd_prune(cache: Cache, older_than_days: float | None, stage: str | None,
               dry_run: bool) -> int:
    now = time.time()
    removed = 0
    entries, others = cache.scan()
    for e in entries:
        if stage and e.stage != stage:
            continue
        if older_than_days is not None and _age(e, now) < older_than_days * 86400:
            continue
        name = f"{e.stage}/{e.key[:12]}"
        held = cache.claim(e.key)
        if held is None:
            print(f"in use, kept: {name}")
            continue
        trash = None
        with held:
            # under the locks: it may have been removed or rewritten since the scan
            if entry_problem(e.path) is not None:
                continue
            if older_than_days is not None and _age(e, now) < older_than_days * 86400:
                continue
            print(("would remove " if dry_run else "removing ") + name)
            removed += 1
            trash = None if dry_run else cache._to_trash(e.path)
        if trash is not None:  # deleted after the locks are released: runs need not wait
            shutil.rmtree(trash, ignore_errors=True)
    others += _prune_tmp(cache, now, dry_run)
    for rel, why in others:
        if not stage or rel.split("/", 1)[0] in (stage, ".tmp"):
            print(f"not a cache entry, left: {rel} ({why})")
    print(f"{removed} entries {'to remove' if dry_run else 'removed'}")
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m pipeline.cache",
                                description="List or prune the stage cache.")
    p.add_argument("--dir", default="outputs/cache", help="cache root (default: outputs/cache)")
    sub = p.add_subparsers(dest="cmd", required=True)
    sub.add_parser("list", help="one row per entry")
    pr = sub.add_parser("prune", help="remove entries (all, or by age or stage); entries a "
                                      "run is using are kept")
    pr.add_argument("--older-than-days", type=float, default=None)
    pr.add_argument("--stage", default=None)
    pr.add_argument("--dry-run", action="store_true")
    args = p.parse_args(argv)
    cache = Cache(Path(args.dir))
    why = not_a_cache(cache.root)
    if why is not None:
        print(f"pipeline.cache: {args.dir} {why}, so it is not a stage cache; "
              f"{args.cmd} refused, nothing changed", file=sys.stderr)
        return 2
    if args.cmd == "list":
        return _cmd_list(cache)
    return _cmd_prune(cache, args.older_than_days, args.stage, args.dry_run)


if __name__ == "__main__":
    sys.exit(main())
