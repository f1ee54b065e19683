"""``python -m pipeline.compare``: a task with each hand, one comparison page that lists
every hand with its figures or the reason it falls short; bad input stops before anything
runs."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest
from markupsafe import escape

from tests.conftest import REPO, assert_bad_input, env_with

HANDS = ["designed", "karlsruhe", "dlr2", "human"]


def compare(*args: str, timeout: float = 1200) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pipeline.compare", *args], cwd=REPO,
                          env=env_with(), capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def egg_page(tmp_path_factory, catalogue_outputs):
    out = tmp_path_factory.mktemp("compare")
    res = compare("task=egg_rotate", "profile=ci", f"hands=[{','.join(HANDS)}]",
                  f"paths.outputs={out}", f"cache.dir={catalogue_outputs / 'cache'}")
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    (page_line,) = [ln for ln in res.stdout.splitlines() if ln.startswith("comparison page:")]
    page = page_line.split(": ", 1)[1].strip()
    return page, json.loads((out / "compare").joinpath(
        next((out / "compare").iterdir()).name, "compare.json").read_text())


def test_the_page_lists_every_hand_with_its_figures_or_its_reason(egg_page):
    from pathlib import Path

    page, table = egg_page
    html = Path(page).read_text()
    rows = {r["hand"]: r for r in table["hands"]}
    assert list(rows) == HANDS
    for hand, r in rows.items():
        assert f'data-hand="{hand}"' in html
        f = r["figures"]
        got_plan = f.get("whole_hand_valid") is not None
        # a hand with a plan has every figure; one without says why
        if got_plan:
            for k in ("joints_total", "link_length_total", "mass", "peak_torque_ratio",
                      "whole_hand_valid"):
                assert f[k] is not None, (hand, k)
        if not (f.get("whole_hand_valid") and f.get("simulated_success")):
            assert r["reason"], hand
            assert (r["reason"].split(":")[0] in ("reference_hand", "whole_hand", "simulate",
                                                  "grasp_quality", "floating", "contacts")
                    or r["reason"].startswith("the hand cannot take the task")), r
            assert str(escape(r["reason"])) in html
        # the hand's size is known whether or not it could do the task
        assert f["joints_total"] >= len(f["joints_per_finger"]) > 0, hand
        assert f["mass"] > 0 and f["link_length_total"] > 0, hand
    # the designed hand is the one built for the task: a plan, with fewer joints than the
    # anthropomorphic human hand
    d = rows["designed"]["figures"]
    assert d["whole_hand_valid"] is True
    assert d["joints_total"] < rows["human"]["figures"]["joints_total"]
    assert "epsilon.png" in html and (Path(page).parent / "epsilon.png").is_file()


@pytest.mark.parametrize("args, key", [
    (["hands=[designed,robonaut]"], "hands[1]"),
    (["hands=[designed,designed]"], "hands[1]"),
    (["hands=[]"], "hands"),
    (["hand=dlr2"], "hand"),
    (["hand.tip_radius=0.01"], "hand"),
    (["workers=0"], "workers"),
    (["task=nope"], "task"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, args, key):
    res = compare(*args, f"paths.outputs={tmp_path / 'out'}", timeout=120)
    assert_bad_input(res, key, tmp_path / "out")
