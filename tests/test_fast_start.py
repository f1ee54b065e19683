"""What a run remembers to start fast (the cache folder's ``.memo``): composed configs by
command line, the imports of code files, compiled templates; and that none of it changes a
run's config, keys or results."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from pipeline import compose_memo as composed, digest
from pipeline.cache import MEMO
from pipeline.runner import config_yaml
from tests.conftest import REPO, env_with, pipeline_args, run_pipeline_cli, stage_states


def _records(outputs: Path) -> list[Path]:
    return sorted((outputs / "cache" / MEMO / "compose").glob("*.json"))


def _run_dirs(outputs: Path) -> list[Path]:
    return sorted((outputs / "runs").iterdir())


def _imported(res: subprocess.CompletedProcess) -> set[str]:
    """The modules a ``python -X importtime`` run imported, from its stderr."""
    return {ln.rsplit("|", 1)[1].strip() for ln in res.stderr.splitlines()
            if ln.startswith("import time:")}


def test_a_repeated_command_line_reuses_its_config_without_loading_hydra(outputs):
    first = run_pipeline_cli(outputs)
    assert first.returncode == 0, first.stderr
    assert len(_records(outputs)) == 1
    cmd = [sys.executable, "-X", "importtime", *pipeline_args(outputs)[1:]]
    again = subprocess.run(cmd, cwd=REPO, env=env_with(), capture_output=True, text=True,
                           timeout=300)
    assert again.returncode == 0, again.stderr[-2000:]
    assert set(stage_states(again.stdout).values()) == {"cached"}
    assert "hydra" not in _imported(again) and "omegaconf" in _imported(again)
    one, two = _run_dirs(outputs)
    assert (one / "config.yaml").read_text() == (two / "config.yaml").read_text()
    # another command line is another record, composed by Hydra
    other = run_pipeline_cli(outputs, "seed=3")
    assert other.returncode == 0 and len(_records(outputs)) == 2


def test_an_edited_config_file_is_composed_afresh(outputs, tmp_path):
    mine = tmp_path / "mine"
    (mine / "profile").mkdir(parents=True)
    profile = mine / "profile" / "mine.yaml"
    profile.write_text("name: first\n")
    args = (f"hydra.searchpath=[file://{REPO / 'tests' / 'conf'},file://{mine}]",
            "profile=mine")

    def run() -> tuple[str, str]:
        res = subprocess.run([sys.executable, "-m", "pipeline", f"paths.outputs={outputs}",
                              "pipeline=fixture", *args], cwd=REPO, env=env_with(),
                             capture_output=True, text=True, timeout=300)
        assert res.returncode == 0, res.stderr
        config = OmegaConf.load(_run_dirs(outputs)[-1] / "config.yaml")
        (record,) = _records(outputs)
        return str(config.profile.name), json.loads(record.read_text())["stamp"]

    name, stamp = run()
    assert name == "first" and run() == (name, stamp)
    profile.write_text("name: other\n")
    os.utime(profile, ns=(time.time_ns(), time.time_ns() + 10**9))
    name, edited = run()
    assert name == "other" and edited != stamp
    # a new option in a group of the search path is seen too
    (mine / "profile" / "spare.yaml").write_text("name: spare\n")
    name, added = run()
    assert name == "other" and added not in (stamp, edited)


def test_bad_input_writes_no_record(outputs):
    res = run_pipeline_cli(outputs, "seed=-1")
    assert res.returncode == 2 and not outputs.exists()


def test_a_record_that_names_code_is_not_used(outputs):
    assert run_pipeline_cli(outputs).returncode == 0
    (rec_path,) = _records(outputs)
    rec = json.loads(rec_path.read_text())
    rec["config"]["task"]["_target_"] = "os.system"
    rec["config"]["seed"] = 11
    rec_path.write_text(json.dumps(rec))
    again = run_pipeline_cli(outputs)
    assert again.returncode == 0, again.stderr
    config = OmegaConf.load(_run_dirs(outputs)[-1] / "config.yaml")
    assert config.seed == 0 and "_target_" not in config.task


def test_a_record_elsewhere_than_the_config_puts_the_cache_is_not_written(tmp_path):
    cache = tmp_path / "elsewhere"
    args = ["paths.outputs=" + str(tmp_path / "out"), f"cache.dir={cache}"]
    assert composed.cache_root(args) == cache.resolve()
    assert composed.cache_root(["paths.outputs=x"]) == (Path("x") / "cache").resolve()
    assert composed.cache_root([]) == (Path("outputs") / "cache").resolve()
    assert composed.cache_root(["paths.outputs=${oc.env:HOME}"]) is None
    cfg = OmegaConf.create({"paths": {"outputs": str(tmp_path / "out")}, "cache": {"dir": None}})
    container = OmegaConf.to_container(cfg)
    composed.store(args, cfg, container, [])  # the config puts the cache under out/
    assert not cache.exists() and not (tmp_path / "out").exists()


def test_the_stamp_sees_size_time_and_new_files(tmp_path):
    (tmp_path / "a.yaml").write_text("x: 1\n")
    (tmp_path / "notes.txt").write_text("not a config\n")
    before = composed.stamp([str(tmp_path)], [])
    assert composed.stamp([str(tmp_path)], []) == before
    (tmp_path / "notes.txt").write_text("still not a config, longer\n")
    assert composed.stamp([str(tmp_path)], []) == before  # search paths: YAML only
    (tmp_path / "b.yml").write_text("y: 2\n")
    with_b = composed.stamp([str(tmp_path)], [])
    assert with_b != before
    os.utime(tmp_path / "a.yaml", ns=(1, 1))
    assert composed.stamp([str(tmp_path)], []) != with_b
    assert composed.stamp([], [str(tmp_path)]) != composed.stamp([str(tmp_path)], [])


def test_the_import_memo_is_used_only_for_an_unchanged_file(tmp_path, monkeypatch):
    pkg = REPO / "pipeline"
    monkeypatch.setattr(digest, "_MEMO", {})
    files = digest.code_files.__wrapped__("pipeline.runner")
    expected = {f: digest._parse_imports(f, "pipeline") for f in files}
    memo = tmp_path / "imports.json"
    for f in files:
        assert digest._imports(f, "pipeline") == expected[f]
    digest.save_memo(memo)
    monkeypatch.setattr(digest, "_MEMO", {})
    digest.load_memo(memo)
    assert set(digest._MEMO) == {str(f) for f in files}
    # a remembered answer is used where size and time match, whatever it says
    runner = str(pkg / "runner.py")
    digest._MEMO[runner][2] = ["pipeline.made_up"]
    assert digest._imports(pkg / "runner.py", "pipeline") == {"pipeline.made_up"}
    digest._MEMO[runner][1] -= 1  # another modification time: parsed again
    assert digest._imports(pkg / "runner.py", "pipeline") == expected[pkg / "runner.py"]
    # an unreadable or foreign memo adds nothing
    monkeypatch.setattr(digest, "_MEMO", {})
    memo.write_text("{not json")
    digest.load_memo(memo)
    memo.write_text(json.dumps({"version": 0, "files": {"x": [1, 2, []]}}))
    digest.load_memo(memo)
    assert digest._MEMO == {}


def test_the_code_digest_is_the_same_with_and_without_the_memo(tmp_path, monkeypatch):
    def fresh() -> str:
        digest.code_files.cache_clear()
        digest.code_digest.cache_clear()
        return digest.code_digest("stages.whole_hand")

    monkeypatch.setattr(digest, "_MEMO", {})
    cold = fresh()
    digest.save_memo(tmp_path / "m.json")
    monkeypatch.setattr(digest, "_MEMO", {})
    digest.load_memo(tmp_path / "m.json")
    assert fresh() == cold
    digest.code_files.cache_clear()
    digest.code_digest.cache_clear()


@pytest.mark.parametrize("value", [
    "null", "1e-3", "yes", "~", "", "ünïcode ✓", "line1\nline2", " lead", "a: b", "#x",
    "0x1F", "2026-12-21", "x" * 200, None, float("inf"), float("nan"), -0.0, 10**30,
    [1, "2", 3.5e-9, True], {"nested": {"k": "v", "n": 1}}])
def test_config_yaml_writes_what_omegaconf_writes(value):
    container = {"key": value, "list": [value], "after": 1}
    assert config_yaml(container) == OmegaConf.to_yaml(OmegaConf.create(container))
