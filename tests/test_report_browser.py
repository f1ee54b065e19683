"""The reports of a real ci run and a real sweep on Dask, loaded in headless Chromium: every
image loads, every link resolves, the console stays clean, the table sorts."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from tests.browser import Browser
from tests.conftest import REPO, env_with
from tests.test_report import synthetic_run

# no skip without a browser: .ci/setup installs Debian's chromium, and the reports must be
# shown to load in one
pytestmark = pytest.mark.slow

#: three cheap catalogue tasks (a translation, another object, a rotation)
TASKS = ("sphere_translate", "ball_translate", "sphere_rotate")


def _run(outputs: Path, cache: Path, *args: str) -> subprocess.CompletedProcess:
    res = subprocess.run([sys.executable, "-m", "pipeline", *args, "profile=ci",
                          f"paths.outputs={outputs}", f"cache.dir={cache}"], cwd=REPO,
                         env=env_with(),
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    return res


def _clean(browser: Browser, page: Path, shot: Path) -> None:
    loaded, ids = browser.load(page)
    assert loaded.images, f"{page}: no images"
    assert loaded.broken_images() == []
    assert loaded.dangling_links(ids) == []
    assert loaded.errors == []
    browser.screenshot(shot)
    assert shot.stat().st_size > 10_000


@pytest.fixture
def browser(tmp_path):
    b = Browser(tmp_path / "chromium-profile")
    yield b
    b.close()


def test_run_and_sweep_reports_in_chromium(tmp_path, browser, catalogue_outputs):
    """The runs and the sweep in a folder of their own; their stages from the catalogue's
    cache, which the regression has filled when it ran first (a report is the same page for
    a stage computed or cached)."""
    outputs, cache = tmp_path / "out", catalogue_outputs / "cache"
    res = _run(outputs, cache, "task=sphere_translate")
    run = Path(res.stdout.split("run directory: ")[1].split()[0])
    page = run / "report.html"
    html = page.read_text()
    for stage in ("motion", "floating", "synthesis", "whole_hand", "grasp_quality", "simulate"):
        assert f'id="stage-{stage}"' in html
    for f in ("hand.urdf", "hand.xml", "scene.mcap", "scene.xml"):
        assert f"/{f}\"" in html
    assert ">fail</td>" not in html and "Validity checks" in html
    # the summary first: the simulated runs' verdicts, and MuJoCo's pictures of the run
    summary = html.split('id="summary"')[1].split('id="config"')[0]
    assert "simulate/render.png" in summary and "simulate/run.webp" in summary
    assert "simulated run, nominal" in summary and "simulated runs, perturbed" in summary
    _clean(browser, page, tmp_path / "run.png")
    video = '#summary ~ .figures img[src$="webp"]'
    assert browser.evaluate(f"document.querySelector('{video}').naturalWidth") == 320
    # it plays: the animation shows another frame a moment later
    import time

    first = browser.element_shot(video)
    time.sleep(1.0)
    assert browser.element_shot(video) != first

    _run(outputs, cache, "-m", "hydra/launcher=dask", "hydra.launcher.n_workers=2",
         "task=" + ",".join(TASKS), "until=floating")
    (sweep,) = (outputs / "multirun").iterdir()
    df = pd.read_csv(sweep / "results.csv")
    assert len(df) == 3 and df["ok"].all()
    assert sorted(df["overrides"].str.extract(r"task=(\w+)")[0]) == sorted(TASKS)
    assert (df["motion.frames"] > 0).all() and (df["floating.friction_ratio_max"] <= 1).all()
    for i in range(3):
        job = json.loads((sweep / str(i) / "job.json").read_text())
        assert job["ok"] and (sweep / str(i) / "run").resolve() == Path(job["run_dir"])
        # the job's lines in Hydra's job log, from its Dask worker
        log = (sweep / str(i) / "app.log").read_text()
        assert "[pipeline.runner][INFO] motion " in log
        assert f"run directory: {job['run_dir']}" in log
        _clean(browser, sweep / str(i) / "run" / "report.html", tmp_path / f"job{i}.png")
    assert {p.name for p in (sweep / "plots").iterdir()} == {"motion.png", "contacts.png",
                                                         "floating.png"}
    _clean(browser, sweep / "report.html", tmp_path / "sweep.png")
    first = "document.querySelector('#jobs tbody tr td').textContent.trim()"
    assert browser.evaluate(first) == "#0"
    browser.evaluate("document.querySelector('#jobs th').click()")  # job, ascending
    browser.evaluate("document.querySelector('#jobs th').click()")  # job, descending
    assert browser.evaluate(first) == "#2"


def test_a_bundled_run_opens_in_chromium_away_from_its_cache(tmp_path, browser,
                                                              catalogue_outputs):
    """A real run bundled (python -m pipeline.report --bundle), unpacked elsewhere: no link
    is left to the cache, and the report loads with every image and file."""
    import zipfile

    res = _run(tmp_path / "out", catalogue_outputs / "cache", "task=sphere_translate")
    run = Path(res.stdout.split("run directory: ")[1].split()[0])
    zipped = tmp_path / "run.zip"
    res = subprocess.run([sys.executable, "-m", "pipeline.report", "--bundle", str(run),
                          str(zipped)], cwd=REPO, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0 and res.stderr == "", res.stderr
    with zipfile.ZipFile(zipped) as zf:
        zf.extractall(tmp_path / "colleague")
    there = tmp_path / "colleague" / run.name
    assert not any(p.is_symlink() for p in there.rglob("*"))
    html = (there / "report.html").read_text()
    for f in ("hand.urdf", "hand.xml", "scene.mcap", "scene.xml"):
        assert f"/{f}\"" in html
    _clean(browser, there / "report.html", tmp_path / "bundled.png")


def test_the_check_fails_on_a_broken_image_or_a_dangling_link(tmp_path, browser, monkeypatch):
    from pipeline.report import write_run_report

    monkeypatch.setenv("PIPELINE_STAGE_PACKAGES", "tests.fixture_stages")
    run = synthetic_run(tmp_path)
    page = write_run_report(run)
    loaded, ids = browser.load(page)
    assert loaded.broken_images() == [] and loaded.dangling_links(ids) == []
    (run / "b" / "plot.png").write_bytes(b"not a png")
    (run / "b" / "hand.urdf").unlink()
    loaded, ids = browser.load(page)
    assert [s.rsplit("/", 1)[1] for s in loaded.broken_images()] == ["plot.png"]
    assert [s.rsplit("/", 1)[1] for s in loaded.dangling_links(ids)] == ["hand.urdf"]
