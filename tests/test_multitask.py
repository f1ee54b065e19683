"""``python -m pipeline multitask=...``: one hand designed for several tasks, each task's
whole-hand plan made and simulated with it; checked from the artifacts."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import REPO, env_with

SET = ["vertical_flip", "translate", "sphere_rotate"]


def multitask(*args: str, timeout: float = 1800) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pipeline", *args], cwd=REPO, env=env_with(),
                          capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def shared(tmp_path_factory, catalogue_outputs):
    out = tmp_path_factory.mktemp("multitask")
    res = multitask("multitask=flip_translate_rotate", "profile=ci", f"paths.outputs={out}",
                    f"cache.dir={catalogue_outputs / 'cache'}")
    (page,) = (out / "multitask").glob("*/multitask.html")
    return res, json.loads((page.parent / "multitask.json").read_text()), page


def test_one_hand_gives_every_task_a_valid_whole_hand_plan(shared):
    from pipeline import api
    from stages.hands.morphology import Hand

    res, doc, page = shared
    assert res.returncode == 0, res.stdout[-4000:] + res.stderr[-3000:]
    assert doc["tasks"] == SET
    hands = []
    for r in doc["rows"]:
        assert r["whole_hand_valid"], (r["task"], r["reason"])
        run = api.load(r["run"])
        wh = run.stages["whole_hand"]
        assert wh.ok and wh.metrics["valid"]
        assert run.stages["shared_hand"].ok and "synthesis" not in run.stages
        hands.append((Path(wh.path) / "morphology.json").read_text())
        # the whole-hand plan keeps the shared hand's finger for each contact
        a = wh.arrays()
        assert a["q"].shape[1] == sum(r["joints_shared"])
        # the joints per finger shown are the shared hand's, and each single-task hand's
        assert r["joints_single"] and len(r["joints_single"]) == len(r["joints_shared"])
    # one morphology: the same hand in every task's run
    first = Hand.from_dict(json.loads(hands[0]))
    for h in hands[1:]:
        other = Hand.from_dict(json.loads(h))
        for f, g in zip(first.fingers, other.fingers):
            np.testing.assert_array_equal(f.lengths, g.lengths)
            np.testing.assert_array_equal(f.axes, g.axes)
            np.testing.assert_array_equal(f.base_pos, g.base_pos)
    assert doc["joints_shared"] == [f.dof for f in first.fingers]
    html = page.read_text()
    for t in SET:
        assert f'data-task="{t}"' in html


@pytest.mark.parametrize("args, key", [
    (["multitask=[vertical_flip]"], "multitask: at least two tasks"),
    (["multitask=[vertical_flip,nope]"], "multitask[1]"),
    (["multitask=[translate,translate]"], "multitask[1]"),
    (["multitask=no_such_set"], "multitask"),
    (["multitask=[translate,vertical_flip]", "hand=karlsruhe"], "hand"),
    (["multitask=[translate,vertical_flip]", "task.mu=-1"], "task.mu"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, args, key):
    res = multitask(*args, f"paths.outputs={tmp_path / 'out'}", timeout=120)
    assert res.returncode == 2, res.stdout + res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"config error: {key}"), res.stderr
    assert not (tmp_path / "out").exists()
