"""``python -m pipeline.cache prune|list``: only a marked cache, only its entries, never an
entry a run is using, never a live writer's directory."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from pipeline import runner
from pipeline.app import compose_config
from pipeline.cache import Cache
from tests.conftest import REPO, TEST_CONF, env_with, stage_states, started

DAY = 86400.0


def cache_cli(root: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pipeline.cache", "--dir", str(root), *args],
                          cwd=REPO, capture_output=True, text=True, timeout=60)


def make_entry(cache: Cache, stage: str, key: str, age_days: float = 0.0) -> Path:
    """An entry as a run commits it, ``age_days`` old by its meta.json."""
    tmp = cache.new_tmp(stage, key)
    (tmp / "metrics.json").write_text(json.dumps({"status": "ok"}))
    (tmp / "meta.json").write_text(json.dumps(
        {"stage": stage, "key": key, "created": time.time() - age_days * DAY}))
    return cache.commit(tmp, stage, key).path


def make_old(path: Path, days: float) -> None:
    t = time.time() - days * DAY
    for p in [*path.rglob("*"), path]:
        os.utime(p, (t, t), follow_symlinks=False)


def key_of(c: str) -> str:
    return c * 64


@pytest.mark.parametrize("cmd", [["prune", "--older-than-days", "30"], ["prune"], ["list"]])
def test_a_folder_that_is_not_a_cache_is_refused(tmp_path, cmd):
    docs = tmp_path / "docs" / "thesis"
    docs.mkdir(parents=True)
    (docs / "a.tex").write_text("hi\n")
    make_old(tmp_path / "docs", 90)
    res = cache_cli(tmp_path, *cmd)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and str(tmp_path) in lines[0] and "CACHEDIR.TAG" in lines[0]
    assert "removing" not in res.stdout
    assert (docs / "a.tex").read_text() == "hi\n"


def test_a_missing_folder_or_another_tools_tag_is_refused(tmp_path):
    res = cache_cli(tmp_path / "nowhere", "prune")
    assert res.returncode == 2 and "does not exist" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    # the cachedir signature alone is another tool's cache
    (tmp_path / "CACHEDIR.TAG").write_text("Signature: 8a477f597d28d172789f06886806bc55\n")
    (tmp_path / "x").mkdir()
    res = cache_cli(tmp_path, "prune")
    assert res.returncode == 2 and "another tool" in res.stderr
    assert (tmp_path / "x").is_dir()


def test_writing_marks_the_cache(tmp_path):
    cache = Cache(tmp_path / "cache")
    make_entry(cache, "a", key_of("1"))
    tag = (tmp_path / "cache" / "CACHEDIR.TAG").read_text().splitlines()
    assert tag[0] == "Signature: 8a477f597d28d172789f06886806bc55"
    assert "# handdesign stage cache" in tag
    assert cache_cli(cache.root, "list").returncode == 0


def test_prune_removes_only_entries_and_lists_the_rest(tmp_path):
    cache = Cache(tmp_path / "cache")
    old = make_entry(cache, "a", key_of("1"), age_days=90)
    young = make_entry(cache, "a", key_of("2"), age_days=1)
    stray = cache.root / "a" / "notes"  # no meta.json
    stray.mkdir()
    (stray / "keep.txt").write_text("mine\n")
    other_key = make_entry(cache, "b", key_of("3"), age_days=90)
    (other_key / "meta.json").write_text(json.dumps(
        {"stage": "b", "key": key_of("4"), "created": 0.0}))
    wrong_stage = make_entry(cache, "c", key_of("5"), age_days=90)
    (wrong_stage / "meta.json").write_text(json.dumps(
        {"stage": "b", "key": key_of("5"), "created": 0.0}))
    for p in (stray, other_key, wrong_stage, old):
        make_old(p, 90)

    dry = cache_cli(cache.root, "prune", "--older-than-days", "30", "--dry-run")
    assert dry.returncode == 0 and "1 entries to remove" in dry.stdout
    assert old.is_dir()

    res = cache_cli(cache.root, "prune", "--older-than-days", "30")
    assert res.returncode == 0, res.stderr
    assert f"removing a/{key_of('1')[:12]}" in res.stdout and "1 entries removed" in res.stdout
    assert not old.exists() and young.is_dir()
    assert (stray / "keep.txt").read_text() == "mine\n"
    assert other_key.is_dir() and wrong_stage.is_dir()
    for rel in ("a/notes", f"b/{key_of('3')}", f"c/{key_of('5')}"):
        assert f"not a cache entry, left: {rel}" in res.stdout

    # without an age, every entry goes, and still nothing else
    res = cache_cli(cache.root, "prune")
    assert "1 entries removed" in res.stdout and not young.exists()
    assert stray.is_dir() and other_key.is_dir() and wrong_stage.is_dir()


def test_prune_during_a_run_keeps_the_entries_it_uses(outputs, tmp_path):
    mark, go = tmp_path / "b-started", tmp_path / "go"
    env = env_with(FIXTURE_WAIT="b", FIXTURE_MARK=str(mark), FIXTURE_GO=str(go))
    cache = outputs / "cache"
    with started(outputs, env, mark) as proc:  # a is committed, b has yet to read it
        (a_entry,) = (cache / "a").iterdir()
        pr = cache_cli(cache, "prune", "--stage", "a")
        assert pr.returncode == 0, pr.stderr
        assert f"in use, kept: a/{a_entry.name[:12]}" in pr.stdout
        assert "0 entries removed" in pr.stdout and a_entry.is_dir()
        go.write_text("go")
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert stage_states(out) == {"a": "computed", "b": "computed", "c": "computed"}
    # the run has ended, so its entries are free to go
    pr = cache_cli(cache, "prune", "--stage", "a")
    assert "1 entries removed" in pr.stdout and not a_entry.exists()


def test_prune_keeps_an_entry_whose_key_is_being_computed(tmp_path):
    cache = Cache(tmp_path / "cache")
    entry = make_entry(cache, "a", key_of("1"), age_days=90)
    with cache.lock(key_of("1")):  # e.g. a forced recompute
        res = cache_cli(cache.root, "prune")
        assert "in use, kept: a/" in res.stdout and entry.is_dir()
    res = cache_cli(cache.root, "prune")
    assert "1 entries removed" in res.stdout and not entry.exists()


def test_a_live_writers_tmp_dir_survives_prune(tmp_path):
    cache = Cache(tmp_path / "cache")
    make_entry(cache, "a", key_of("1"))
    live_key, dead_key = key_of("2"), key_of("3")
    with cache.lock(live_key):  # as the runner holds it while it writes
        live = cache.new_tmp("b", live_key)
        (live / "artifact.npz").write_bytes(b"half")
        dead = cache.new_tmp("b", dead_key)  # its writer was killed: nobody holds its lock
        trash = cache.root / ".tmp" / "trash-0123"
        trash.mkdir()
        for d in (live, dead, trash):
            make_old(d, 1)
        res = cache_cli(cache.root, "prune", "--stage", "zzz")
        assert res.returncode == 0, res.stderr
        assert live.is_dir() and (live / "artifact.npz").read_bytes() == b"half"
        assert not dead.exists() and not trash.exists()
    # once its writer is gone, the same directory is a leftover
    res = cache_cli(cache.root, "prune", "--stage", "zzz")
    assert not live.exists()
    # a young leftover is kept for an hour
    young = cache.new_tmp("b", dead_key)
    cache_cli(cache.root, "prune", "--stage", "zzz")
    assert young.is_dir()


def test_shared_holds_and_the_exclusive_claim(tmp_path):
    cache = Cache(tmp_path / "cache")
    key = key_of("a")
    first, second = cache.hold(key), cache.hold(key)  # shared: two runs at once
    assert cache.try_exclusive(key) is None and cache.claim(key) is None
    first.close()
    assert cache.try_exclusive(key) is None  # still held by the second
    second.close()
    excl = cache.try_exclusive(key)
    assert excl is not None

    # a run's hold waits while a prune holds the key exclusively, then goes on
    got: list = []
    waiter = threading.Thread(target=lambda: got.append(cache.hold(key)))
    waiter.start()
    time.sleep(0.2)
    assert got == []
    excl.close()
    waiter.join(timeout=5)
    assert len(got) == 1
    got[0].close()

    # the claim also needs the compute lock, and releases both
    with cache.lock(key):
        assert cache.claim(key) is None
    claim = cache.claim(key)
    assert claim is not None
    assert cache.try_exclusive(key) is None
    claim.close()
    with cache.hold(key):
        assert cache.claim(key) is None
    assert cache.claim(key) is not None


def _fixture_cfg(outputs: Path, monkeypatch):
    monkeypatch.setenv("PIPELINE_STAGE_PACKAGES", "tests.fixture_stages")
    return compose_config([f"paths.outputs={outputs}", f"hydra.searchpath=[file://{TEST_CONF}]",
                           "pipeline=fixture"])


def test_a_run_holds_its_entries_until_it_ends(outputs, monkeypatch):
    cfg = _fixture_cfg(outputs, monkeypatch)
    cache = Cache(outputs / "cache")
    held_during: dict[str, bool] = {}
    raise_at_b = []
    print_line = runner._print_line

    def check(rec, stage):
        claim = cache.claim(rec.key)
        held_during[rec.name] = claim is None
        if claim is not None:
            claim.close()
        print_line(rec, stage)
        if rec.name == "b" and raise_at_b:
            raise RuntimeError("interrupted")

    monkeypatch.setattr(runner, "_print_line", check)
    result = runner.run_pipeline(cfg, runner.prepare(cfg))
    assert result.ok and held_during == {"a": True, "b": True, "c": True}
    for rec in result.records.values():
        claim = cache.claim(rec.key)
        assert claim is not None, rec.name
        claim.close()

    # an exception ends the run too, and releases what it held
    raise_at_b.append(True)
    with pytest.raises(RuntimeError, match="interrupted"):
        runner.run_pipeline(cfg, runner.prepare(cfg))
    for rec in result.records.values():
        claim = cache.claim(rec.key)
        assert claim is not None, rec.name
        claim.close()
