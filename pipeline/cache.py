"""Content-addressed cache of stage entries.

Layout under the cache root::

    <stage>/<key>/            one entry: artifact.npz, metrics.json, meta.json, stage files,
                              checksums.json (sha256 of every other file)
    .tmp/                     entries being written (renamed into place when complete)
    .locks/<key>.lock         one lock per key, so concurrent jobs compute a key once

An entry appears only by an atomic rename of a complete directory, so a killed writer leaves
nothing under ``<stage>/``. On read every file's checksum is verified; a bad entry is moved
out and recomputed. Run ``python -m pipeline.cache list|prune``.
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

from filelock import FileLock

from pipeline.artifacts import load_arrays, read_json, write_json
from pipeline.digest import file_sha256

CHECKSUMS = "checksums.json"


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


class Cache:
    def __init__(self, root: Path) -> None:
        self.root = Path(root)

    def entry_dir(self, stage: str, key: str) -> Path:
        return self.root / stage / key

    def lock(self, key: str) -> FileLock:
        locks = self.root / ".locks"
        locks.mkdir(parents=True, exist_ok=True)
        return FileLock(str(locks / f"{key}.lock"))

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

    def _discard(self, path: Path) -> None:
        trash = self.root / ".tmp" / f"trash-{uuid.uuid4().hex}"
        trash.parent.mkdir(parents=True, exist_ok=True)
        try:
            os.rename(path, trash)
        except FileNotFoundError:
            return
        shutil.rmtree(trash, ignore_errors=True)

    def new_tmp(self, stage: str, key: str) -> Path:
        tmp = self.root / ".tmp" / f"{stage}-{key[:16]}-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        tmp.mkdir(parents=True)
        return tmp

    def commit(self, tmp: Path, stage: str, key: str) -> Entry:
        """Seal ``tmp`` with checksums and rename it into place (atomic on one filesystem)."""
        write_checksums(tmp)
        final = self.entry_dir(stage, key)
        final.parent.mkdir(parents=True, exist_ok=True)
        if final.exists():  # written meanwhile by a process that did not take the lock
            self._discard(final)
        os.rename(tmp, final)
        return Entry(stage, key, final)

    def entries(self) -> Iterator[Entry]:
        if not self.root.is_dir():
            return
        for stage_dir in sorted(self.root.iterdir()):
            if stage_dir.name.startswith(".") or not stage_dir.is_dir():
                continue
            for d in sorted(stage_dir.iterdir()):
                if d.is_dir():
                    yield Entry(stage_dir.name, d.name, d)


def _size(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def _cmd_list(cache: Cache) -> int:
    from rich.console import Console
    from rich.table import Table

    table = Table("stage", "key", "task", "status", "seconds", "size", "created")
    n = 0
    for e in cache.entries():
        try:
            meta, metrics = e.meta, e.metrics
        except (OSError, ValueError):
            meta, metrics = {}, {"status": "unreadable"}
        created = meta.get("created", 0.0)
        table.add_row(e.stage, e.key[:12], str(meta.get("task", "")),
                      str(metrics.get("status", "")), f"{meta.get('seconds', 0.0):.2f}",
                      f"{_size(e.path) / 1024:.0f} KiB",
                      time.strftime("%Y-%m-%d %H:%M", time.localtime(created)))
        n += 1
    Console().print(table)
    print(f"{n} entries in {cache.root}")
    return 0


def _cmd_prune(cache: Cache, older_than_days: float | None, stage: str | None,
               dry_run: bool) -> int:
    now = time.time()
    removed = 0
    for e in list(cache.entries()):
        if stage and e.stage != stage:
            continue
        if older_than_days is not None:
            try:
                created = e.meta.get("created", 0.0)
            except (OSError, ValueError):
                created = 0.0
            if now - created < older_than_days * 86400:
                continue
        print(("would remove " if dry_run else "removing ") + f"{e.stage}/{e.key[:12]}")
        if not dry_run:
            cache._discard(e.path)
        removed += 1
    tmp = cache.root / ".tmp"
    if tmp.is_dir() and not dry_run:
        # leftovers of killed writers; a writer that is alive holds its key's lock
        for d in tmp.iterdir():
            if now - d.stat().st_mtime > 3600:
                shutil.rmtree(d, ignore_errors=True)
    print(f"{removed} entries {'to remove' if dry_run else 'removed'}")
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m pipeline.cache",
                                description="List or prune the stage cache.")
    p.add_argument("--dir", default="outputs/cache", help="cache root (default: outputs/cache)")
    sub = p.add_subparsers(dest="cmd", required=True)
    sub.add_parser("list", help="one row per entry")
    pr = sub.add_parser("prune", help="remove entries (all, or by age or stage)")
    pr.add_argument("--older-than-days", type=float, default=None)
    pr.add_argument("--stage", default=None)
    pr.add_argument("--dry-run", action="store_true")
    args = p.parse_args(argv)
    cache = Cache(Path(args.dir))
    if args.cmd == "list":
        return _cmd_list(cache)
    return _cmd_prune(cache, args.older_than_days, args.stage, args.dry_run)


if __name__ == "__main__":
    sys.exit(main())
