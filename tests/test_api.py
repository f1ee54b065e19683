"""pipeline.api: runs from Python, outside and inside a Hydra context of someone else's."""
from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from pipeline import api
from pipeline.errors import ConfigError
from tests.conftest import REPO, TEST_CONF


def _fixture(outputs: Path, *extra: str) -> list[str]:
    """The engine's fixture DAG (three quick stages), as the engine tests use it."""
    return [f"paths.outputs={outputs}", f"hydra.searchpath=[file://{TEST_CONF}]",
            "pipeline=fixture", *extra]


def test_run_returns_the_stages_metrics_arrays_and_path(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PIPELINE_STAGE_PACKAGES", "tests.fixture_stages")
    run = api.run(_fixture(tmp_path / "out"))
    assert run.ok and run.path.is_dir() and run.path.is_relative_to(tmp_path / "out")
    assert list(run.stages) == ["a", "b", "c"]
    assert {s.state for s in run.stages.values()} == {"computed"}
    again = api.run(_fixture(tmp_path / "out"))
    assert {s.state for s in again.stages.values()} == {"cached"}
    assert again.path != run.path
    for name, stage in run.stages.items():
        assert stage.metrics == again.metrics(name) and stage.metrics["status"] == "ok"
        got = again.arrays(name)
        for k, v in stage.arrays().items():
            np.testing.assert_array_equal(got[k], v)
    assert any(stage.arrays() for stage in run.stages.values())
    assert capsys.readouterr().out == ""  # quiet by default
    loaded = api.load(run.path)
    assert loaded.ok and loaded.metrics("c") == run.metrics("c")
    with pytest.raises(KeyError, match="not a stage of this run"):
        run.arrays("nope")


def test_bad_input_raises_before_anything_is_written(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(ConfigError) as err:
        api.run(["task=no_such_task", f"paths.outputs={out}"])
    assert err.value.line().startswith("config error: task:") and "vertical_flip" in str(err.value)
    with pytest.raises(ConfigError, match="task.mu"):
        api.run(["task.mu=-1", f"paths.outputs={out}"])
    assert not out.exists()


def test_not_quiet_shows_the_stage_lines(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PIPELINE_STAGE_PACKAGES", "tests.fixture_stages")
    api.run(_fixture(tmp_path / "out"), quiet=False)
    lines = capsys.readouterr().out.splitlines()
    assert [ln.split()[:2] for ln in lines[:3]] == [["a", "computed"], ["b", "computed"],
                                                     ["c", "computed"]]


def test_run_inside_someone_elses_hydra_context(tmp_path, monkeypatch):
    """A notebook's ``initialize`` of its own configs stays as it was around the call."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    monkeypatch.setenv("PIPELINE_STAGE_PACKAGES", "tests.fixture_stages")
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notebook.yaml").write_text("answer: 42\n")
    with initialize_config_dir(config_dir=str(mine), version_base="1.3"):
        run = api.run(_fixture(tmp_path / "out"))
        assert run.ok
        assert GlobalHydra.instance().is_initialized()
        assert compose("notebook").answer == 42
    assert not GlobalHydra.instance().is_initialized()


@pytest.mark.slow
def test_run_inside_a_hydra_app(tmp_path):
    """From the task function of a Hydra app of one's own (its own config, its own run)."""
    app = tmp_path / "app"
    app.mkdir()
    (app / "conf.yaml").write_text("outputs: ???\n")
    (app / "my_app.py").write_text(textwrap.dedent(f"""
        import hydra
        from hydra.core.hydra_config import HydraConfig
        from pipeline import api

        @hydra.main(version_base="1.3", config_path=".", config_name="conf")
        def main(cfg):
            run = api.run(["paths.outputs=" + cfg.outputs,
                           "hydra.searchpath=[file://{TEST_CONF}]", "pipeline=fixture"])
            assert HydraConfig.get().job.name == "my_app"  # the app's own context is back
            print("RESULT", run.ok, sorted(run.stages))

        main()
    """))
    env = {"PIPELINE_STAGE_PACKAGES": "tests.fixture_stages", "PYTHONPATH": str(REPO),
           "PATH": "/usr/bin:/bin"}
    res = subprocess.run([sys.executable, str(app / "my_app.py"), f"outputs={tmp_path / 'o'}",
                          f"hydra.run.dir={tmp_path / 'hydra'}"], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    assert "RESULT True ['a', 'b', 'c']" in res.stdout


def test_a_used_stage_is_read_where_it_has_an_entry_and_run_without_where_it_failed(
        tmp_path, monkeypatch):
    """``uses``: c runs after b and reads b's entry when b has one; when b fails, c still
    runs, without it, under another key; selecting c selects b."""
    import json

    monkeypatch.setenv("PIPELINE_STAGE_PACKAGES", "tests.fixture_stages")
    args = _fixture(tmp_path / "out", "pipeline.stages.c.needs=[a]",
                    "+pipeline.stages.c.uses=[b]")
    both = api.run(args)
    assert both.ok and both.metrics("c")["value"] == 3.0 + 1.0 + 3.0  # c + a + b (b + a)
    without = api.run(args + ["stage.fail=b"])
    assert without.stages["b"].state == "failed" and without.stages["c"].state == "computed"
    assert without.metrics("c")["value"] == 3.0 + 1.0

    def meta(run, stage: str) -> dict:
        return json.loads((run.stages[stage].path / "meta.json").read_text())

    key = {s: meta(both, s)["key"] for s in ("a", "b")}
    assert meta(both, "c")["key_inputs"]["upstream"] == key
    assert meta(without, "c")["key_inputs"]["upstream"] == {"a": key["a"], "b": "absent"}
    assert list(api.run(args + ["until=c"]).stages) == ["a", "b", "c"]
    with pytest.raises(ConfigError, match="pipeline.stages.c.uses"):
        api.run(_fixture(tmp_path / "out", "+pipeline.stages.c.uses=[zzz]"))
