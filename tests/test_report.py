"""The run and sweep reports, built from synthetic run and multirun directories."""
from __future__ import annotations

import json
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import matplotlib
import pytest

from pipeline.app import compose_config
from pipeline.report import write_run_report, write_sweep_report
from pipeline.report.checks import judge
from pipeline.report.jobs import record_job
from pipeline.runner import run_pipeline
from tests.conftest import REPO, TEST_CONF

matplotlib.use("Agg")


class Refs(HTMLParser):
    """Every image source and link target of a page."""

    def __init__(self) -> None:
        super().__init__()
        self.images: list[str] = []
        self.links: list[str] = []

    def handle_starttag(self, tag: str, attrs: list) -> None:
        a = dict(attrs)
        if tag == "img":
            self.images.append(a["src"])
        elif tag == "a" and a.get("href"):
            self.links.append(a["href"])


def refs(page: Path) -> Refs:
    r = Refs()
    r.feed(page.read_text())
    return r


def _png(path: Path) -> None:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(1, 1))
    ax.plot([0, 1], [0, 1])
    fig.savefig(path, dpi=20)
    plt.close(fig)


def synthetic_run(root: Path, value: float = 3.0, floor: float = 1.0) -> Path:
    """A run directory as the runner writes it: a, b computed (b with a figure, a URDF and an
    MCAP), c failed, d not reached; the entries in a cache folder linked from the run."""
    run = root / "runs" / f"run_{value}"
    run.mkdir(parents=True)
    (run / "config.yaml").write_text(
        "task:\n  name: synthetic\n  description: a made-up run\nstage:\n  b: 2.0\n"
        "pipeline:\n  bars: tests.fixture_stages.bars\n  stages:\n"
        "    a: {summary: [value]}\n    b: {summary: [value, missing]}\n    c: {summary: []}\n")
    stages = {}
    for name, metrics in (("a", {"value": 1.0, "status": "ok", "converged": True}),
                          ("b", {"value": value, "floor": floor, "valid": value <= 2.0,
                                 "status": "ok", "converged": True})):
        entry = root / "cache" / name / f"key{name}{value}"
        entry.mkdir(parents=True)
        (entry / "metrics.json").write_text(json.dumps(metrics))
        (run / name).symlink_to(entry, target_is_directory=True)
        stages[name] = {"key": f"key{name}", "state": "computed", "status": "ok",
                        "seconds": 0.5, "path": str(entry), "reason": "", "metrics": metrics}
    _png(run / "b" / "plot.png")
    (run / "b" / "hand.urdf").write_text("<robot name='x'/>")
    (run / "b" / "scene.mcap").write_bytes(b"\x89MCAP0\r\n")
    failed = run / "failed" / "c"
    failed.mkdir(parents=True)
    (failed / "traceback.txt").write_text("Traceback: boom\n")
    stages["c"] = {"key": "keyc", "state": "failed", "status": "error", "seconds": 0.1,
                   "path": str(failed), "reason": "RuntimeError: boom", "metrics": {}}
    (run / "manifest.json").write_text(json.dumps({
        "run_dir": str(run), "selected": ["a", "b", "c", "d"], "complete": False, "ok": False,
        "stages": stages}))
    return run


@pytest.fixture
def fixture_packages(monkeypatch):
    monkeypatch.setenv("PIPELINE_STAGE_PACKAGES", "tests.fixture_stages")


def _resolves(page: Path, ref: str) -> bool:
    from urllib.parse import unquote

    return (page.parent / unquote(ref.split("#")[0])).exists()


def test_run_report_shows_every_stage_its_checks_figures_and_files(tmp_path, fixture_packages):
    run = synthetic_run(tmp_path)
    page = write_run_report(run)
    html = page.read_text()
    assert page == run / "report.html"
    for name in ("a", "b", "c", "d"):
        assert f'id="stage-{name}"' in html
    assert "a made-up run" in html and "RuntimeError: boom" in html and "not run" in html
    r = refs(page)
    assert r.images == ["b/plot.png"]
    assert {"b/hand.urdf", "b/scene.mcap", "failed/c/traceback.txt", "config.yaml",
            "manifest.json"} <= set(r.links)
    assert all(_resolves(page, x) for x in r.images + r.links if not x.startswith("#"))
    # b's value 3.0 misses the bar 2.0 (from the config) and holds the bar "floor" (a metric)
    assert ">value</td><td class=\"num\">3</td><td>&lt;=</td><td class=\"num\">2</td>" in html
    rows = judge([{"check": "valid", "figure": "value", "op": "<=", "bar": 2.0},
                  {"check": "valid", "figure": "value", "op": ">=", "bar": "floor"}],
                 {"value": 3.0, "floor": 1.0, "valid": False})
    assert [(c.passed, c.bar, c.verdict) for c in rows] == [(False, 2.0, False),
                                                            (True, 1.0, False)]
    assert "not_reported" not in html  # a bar for a figure the stage did not report


def test_judge_bars():
    rows = [{"check": "ok", "figure": "x", "op": "==", "bar": "y"},
            {"check": "ok", "figure": "x", "op": "<=", "bar": "absent"},
            {"check": "ok", "figure": "z", "op": ">=", "bar": 0}]
    got = judge(rows, {"x": 2, "y": 2, "z": "nan", "ok": True})
    assert [c.passed for c in got] == [True, None, None]
    assert [c.verdict for c in got] == [True, True, True]
    assert judge(rows, {"x": 1, "y": 2})[0].passed is False


def test_a_bad_bar_table_leaves_the_verdicts(tmp_path, fixture_packages):
    run = synthetic_run(tmp_path)
    text = (run / "config.yaml").read_text().replace("tests.fixture_stages.bars", "os.system")
    (run / "config.yaml").write_text(text)
    html = write_run_report(run).read_text()
    assert "bars not shown" in html and "pipeline.bars" in html
    assert "must resolve inside the package" in html


def test_runner_writes_the_report_and_metrics_and_survives_a_broken_report(
        tmp_path, fixture_packages, monkeypatch, capsys):
    args = [f"hydra.searchpath=[file://{TEST_CONF}]", "pipeline=fixture",
            f"paths.outputs={tmp_path / 'out'}"]
    result = run_pipeline(compose_config(args))
    manifest = json.loads((result.run_dir / "manifest.json").read_text())
    assert manifest["stages"]["c"]["metrics"]["value"] == 6.0
    html = (result.run_dir / "report.html").read_text()
    assert 'id="stage-c"' in html and ">6</td>" in html

    def broken(run_dir: Path, *args: object) -> Path:
        raise OSError("disk on fire")

    monkeypatch.setattr("pipeline.runner.write_run_report", broken)
    again = run_pipeline(compose_config(args))
    assert again.ok and not (again.run_dir / "report.html").exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "report" in err[0] and "disk on fire" in err[0]


def synthetic_sweep(root: Path, n: int = 3) -> Path:
    sweep = root / "multirun" / "stamp"
    for i in range(n):
        run = synthetic_run(root, value=1.0 + i, floor=0.5)
        write_run_report(run)
        record_job(sweep / str(i), i, [f"stage.b={1.0 + i}", "profile=ci"], run, i % 2 == 0)
    (sweep / str(n)).mkdir()  # a job whose worker died before it recorded anything
    return sweep


def test_sweep_report_rows_csv_plots_and_links(tmp_path, fixture_packages):
    import pandas as pd

    sweep = synthetic_sweep(tmp_path)
    assert json.loads((sweep / "1" / "job.json").read_text())["ok"] is False
    assert (sweep / "1" / "run" / "report.html").is_file()
    page = write_sweep_report(sweep)
    df = pd.read_csv(sweep / "results.csv")
    assert list(df["job"]) == [0, 1, 2, 3]
    assert list(df["b.value"].iloc[:3]) == [1.0, 2.0, 3.0] and df["b.value"].isna().iloc[3]
    assert list(df["ok"]) == [True, False, True, False]
    assert list(df["c.state"].iloc[:3]) == ["failed"] * 3
    r = refs(page)
    assert sorted(r.images) == ["plots/a.png", "plots/b.png"]
    assert [x for x in r.links if x.endswith("report.html")] == [
        f"{i}/run/report.html" for i in range(3)]
    assert all(_resolves(page, x) for x in r.images + r.links)
    html = page.read_text()
    assert html.count("<tr>") == 1 + 4  # the heading and one row per job
    assert "Every job: <code>profile=ci</code>" in html


@pytest.mark.parametrize("arg", ["/no/such/dir", "README.md", ""])
def test_rebuild_command_refuses_a_bad_path(arg, tmp_path):
    res = subprocess.run([sys.executable, "-m", "pipeline.report", arg], cwd=REPO,
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 2
    assert len(res.stderr.strip().splitlines()) == 1 and res.stdout == ""


def test_rebuild_command_rebuilds_a_run_and_a_sweep(tmp_path):
    sweep = synthetic_sweep(tmp_path, n=2)
    run = sweep / "0" / "run"
    (run / "report.html").unlink()
    env = {**__import__("os").environ, "PIPELINE_STAGE_PACKAGES": "tests.fixture_stages"}
    for target, page in ((run, run / "report.html"), (sweep, sweep / "report.html")):
        res = subprocess.run([sys.executable, "-m", "pipeline.report", str(target)], cwd=REPO,
                             capture_output=True, text=True, timeout=60, env=env)
        assert res.returncode == 0, res.stderr
        assert page.is_file() and res.stdout.strip() == str(page)


def _fixture_run(outputs: Path) -> Path:
    args = [f"hydra.searchpath=[file://{TEST_CONF}]", "pipeline=fixture",
            f"paths.outputs={outputs}"]
    return run_pipeline(compose_config(args)).run_dir


def test_a_run_folder_links_its_entries_relatively_and_moves_with_its_outputs(
        tmp_path, fixture_packages):
    import os
    import shutil

    run = _fixture_run(tmp_path / "out")
    for stage in ("a", "b", "c"):
        assert not os.path.isabs(os.readlink(run / stage))
    moved = tmp_path / "elsewhere"
    shutil.move(str(tmp_path / "out"), moved)
    run = moved / "runs" / run.name
    page = write_run_report(run)
    assert all((run / s / "artifact.npz").is_file() for s in ("a", "b", "c"))
    r = refs(page)
    assert all(_resolves(page, x) for x in r.images + r.links if not x.startswith("#"))


def test_a_bundle_opens_with_every_file_where_the_cache_is_not(tmp_path, fixture_packages):
    import shutil
    import zipfile

    out = tmp_path / "out"
    run = _fixture_run(out)
    res = subprocess.run([sys.executable, "-m", "pipeline.report", "--bundle", str(run),
                          str(tmp_path / "run.zip")], cwd=REPO, capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0 and res.stderr == "", res.stderr
    shutil.rmtree(out)  # the cache and the run: only the zip is left
    with zipfile.ZipFile(tmp_path / "run.zip") as zf:
        zf.extractall(tmp_path / "colleague")
    there = tmp_path / "colleague" / run.name
    assert not any(p.is_symlink() for p in there.rglob("*"))
    page = there / "report.html"
    r = refs(page)
    assert r.links and all(_resolves(page, x) for x in r.links if not x.startswith("#"))
    for stage in ("a", "b", "c"):
        assert (there / stage / "artifact.npz").is_file()
        assert (there / stage / "metrics.json").is_file()
    # a zip inside the run folder, or a folder that is not a run, is refused in one line
    inside = subprocess.run([sys.executable, "-m", "pipeline.report", "--bundle", str(there),
                             str(there / "x.zip")], cwd=REPO, capture_output=True, text=True)
    assert inside.returncode == 2 and len(inside.stderr.strip().splitlines()) == 1
    assert not (there / "x.zip").exists()
    other = subprocess.run([sys.executable, "-m", "pipeline.report", "--bundle",
                            str(tmp_path), str(tmp_path / "y.zip")], cwd=REPO,
                           capture_output=True, text=True)
    assert other.returncode == 2 and "not a run directory" in other.stderr
    assert not (tmp_path / "y.zip").exists()


def test_a_pruned_entry_is_named_by_the_report_and_the_bundle(tmp_path, fixture_packages):
    import shutil

    run = _fixture_run(tmp_path / "out")
    shutil.rmtree((run / "b").resolve())  # as a prune removes an entry
    html = write_run_report(run).read_text()
    section = html.split('id="stage-b"')[1].split("<h2")[0]
    assert "gone: the cache entry this run links is no longer there" in section
    assert "gone:" not in html.split('id="stage-c"')[1]
    res = subprocess.run([sys.executable, "-m", "pipeline.report", "--bundle", str(run),
                          str(tmp_path / "run.zip")], cwd=REPO, capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0
    assert res.stderr.strip().splitlines() == [
        "report: --bundle: b: its cache entry is gone (pruned); bundled without its files"]


def test_the_summary_comes_first_with_the_verdicts_the_hand_and_the_rendered_run(tmp_path):
    """``pipeline.summary`` (stages.summary): the simulated runs' verdicts, the hand, the key
    figures and the rendered run, above the stages."""
    run = tmp_path / "runs" / "r"
    sim = tmp_path / "cache" / "simulate" / "k"
    sim.mkdir(parents=True)
    run.mkdir(parents=True)
    (run / "simulate").symlink_to(sim, target_is_directory=True)
    _png(sim / "render.png")
    _png(sim / "run.webp")
    hand = run / "whole_hand"
    hand.mkdir()
    (hand / "morphology.json").write_text(json.dumps({"name": "designed", "fingers": [
        {"axes": [[0, 0, 1]] * 3, "lengths": [0.04, 0.04, 0.03]},
        {"axes": [[0, 0, 1]] * 2, "lengths": [0.05, 0.05]}]}))
    (hand / "hand.urdf").write_text("<robot name='h'><link name='palm'><inertial>"
                                    "<mass value='0.03'/></inertial></link><link name='l1'>"
                                    "<inertial><mass value='0.0125'/></inertial></link></robot>")
    (run / "config.yaml").write_text(
        "task:\n  name: summarised\npipeline:\n  summary: stages.summary.run_summary\n"
        "  stages:\n    simulate: {summary: []}\n")
    metrics = {"success": True, "success_rate": 0.75, "perturbed_samples": 8,
               "position_error_max": 0.002, "status": "ok"}
    (run / "manifest.json").write_text(json.dumps({
        "run_dir": str(run), "selected": ["simulate"], "complete": True, "ok": True,
        "stages": {"simulate": {"key": "k", "state": "computed", "status": "ok",
                                "seconds": 1.0, "path": str(sim), "reason": "",
                                "metrics": metrics}}}))
    html = write_run_report(run).read_text()
    top = html.split('id="summary"')[1].split('id="config"')[0]
    assert html.index('id="summary"') < html.index('id="stage-simulate"')
    assert "simulate/render.png" in top and "simulate/run.webp" in top
    assert "75 % of 8 draws" in top and ">success<" in top
    assert "2 fingers, joints 3 + 2 = 5" in top and "0.002" in top
    assert "mass, its links and palm (kg)</th><td class=\"num\">0.0425<" in top
    r = refs(write_run_report(run))
    assert {"simulate/render.png", "simulate/run.webp"} <= set(r.images)
    assert all(_resolves(run / "report.html", x) for x in r.images)


def test_a_limit_that_informs_is_shown_as_such_not_as_a_failure(tmp_path):
    """The contacts stage's within_limits (the automatic choice's limits, measured for
    hand-written contacts) outside its bars: shown as information, never as a failure."""
    run = tmp_path / "runs" / "r"
    run.mkdir(parents=True)
    (run / "config.yaml").write_text(
        "task:\n  name: given\nstage:\n  contacts: {approach_deg: 60.0, tip_radius: 0.008,"
        " table_clearance: 0.002}\npipeline:\n  bars: stages.checks.bars\n"
        "  stages:\n    contacts: {summary: []}\n")
    metrics = {"approach_angle_max_deg": 95.0, "separation_min": 0.04, "contacts_allowed": 2,
               "n_contacts": 3, "within_limits": False, "status": "ok"}
    (run / "manifest.json").write_text(json.dumps({
        "run_dir": str(run), "selected": ["contacts"], "complete": True, "ok": True,
        "stages": {"contacts": {"key": "k", "state": "computed", "status": "ok",
                                "seconds": 1.0, "path": "", "reason": "",
                                "metrics": metrics}}}))
    html = write_run_report(run).read_text()
    section = html.split('id="stage-contacts"')[1]
    assert ">fail</td>" not in section and ">outside</td>" in section
    assert 'class="info">outside' in section and "not a bar it must hold" in section
    # a bar the stage must hold still fails in red
    from pipeline.report.checks import judge

    (c,) = judge([{"check": "valid", "figure": "x", "op": "<=", "bar": 1.0}],
                 {"x": 2.0, "valid": False})
    assert c.passed is False and c.info is False
