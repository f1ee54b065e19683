"""A run folder as one zip that travels: ``python -m pipeline.report --bundle RUN_DIR OUT.zip``.

A run folder links its stages' cache entries; sent as it is, a colleague gets links to a
cache they do not have. The bundle holds the run folder with every linked entry's files
copied in under the link's name, so the report and every file it links open from wherever
the zip is unpacked. A stage whose entry is gone (pruned) is bundled without its files and
named on stderr.
"""
from __future__ import annotations

import os
import sys
import zipfile
from pathlib import Path


def _files(folder: Path) -> list[Path]:
    """Every file under ``folder``, following links to folders (a run's stage links)."""
    out = []
    for root, dirs, files in os.walk(folder, followlinks=True):
        dirs.sort()
        # a link whose entry is gone is not a file (bundle names those stages)
        out += [Path(root) / f for f in sorted(files) if (Path(root) / f).is_file()]
    return out


def bundle(run_dir: Path, out: Path) -> tuple[int, list[str]]:
    """Write ``out`` (a zip whose top folder is the run folder's name); returns the number
    of files written and the stages whose linked entries are gone. Written to a temporary
    name and renamed: a reader never sees half a zip."""
    run_dir = Path(run_dir)
    gone = sorted(p.name for p in run_dir.iterdir() if p.is_symlink() and not p.exists())
    files = _files(run_dir)
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    try:
        with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            for f in files:
                zf.write(f, Path(run_dir.name) / f.relative_to(run_dir))
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    return len(files), gone


def main(run_dir: Path, out: Path) -> int:
    if out.resolve().is_relative_to(run_dir.resolve()):
        print(f"report: --bundle: {out}: the zip must be written outside the run folder",
              file=sys.stderr)
        return 2
    try:
        n, gone = bundle(run_dir, out)
    except OSError as exc:
        print(f"report: --bundle: {out}: {exc.strerror or exc}", file=sys.stderr)
        return 1
    for name in gone:
        print(f"report: --bundle: {name}: its cache entry is gone (pruned); bundled without "
              "its files", file=sys.stderr)
    print(f"{out} ({n} files)")
    return 0
