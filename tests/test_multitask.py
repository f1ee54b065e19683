"""``python -m pipeline multitask=...``: one hand designed for several tasks, each task's
whole-hand plan made and simulated with it; checked from the artifacts."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from omegaconf import OmegaConf

from stages.lib.geometry.shapes import make_shape
from tests.conftest import REPO, assert_bad_input, env_with
from tests.physics import assert_executable, assert_plan_physics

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


def test_one_hand_for_three_tasks(shared):
    """One morphology in every task's run, its joints per finger against each task's own
    hand, and each task's verdict with it: a valid whole-hand plan that the simulation
    executes, or the bar it misses."""
    from pipeline import api
    from stages.lib.hands.morphology import Hand

    res, doc, page = shared
    assert doc["tasks"] == SET
    rows = {r["task"]: r for r in doc["rows"]}
    # the exit code says whether every plan is valid
    assert (res.returncode == 0) == all(r["whole_hand_valid"] for r in rows.values()), \
        res.stdout[-4000:] + res.stderr[-3000:]
    hands = []
    for t, r in rows.items():
        run = api.load(r["run"])
        assert run.stages["shared_hand"].ok and "synthesis" not in run.stages
        wh = run.stages["whole_hand"]
        assert wh.ok == r["whole_hand_valid"]
        if wh.ok:
            assert wh.metrics["valid"]
            a = wh.arrays()
            assert a["q"].shape[1] == sum(r["joints_shared"])
            assert r["simulated_success"] is not None
            # the plan's physics and its executability between the frames, from the
            # artifact and the exported hand.urdf alone
            cfg = OmegaConf.load(run.path / "config.yaml")
            meta = json.loads((wh.path / "meta.json").read_text())
            assert_plan_physics(a, meta, make_shape(dict(cfg.object)))
            assert_executable(wh.path, a, meta, cfg)
        else:
            assert r["reason"].startswith("whole_hand: "), r
        hands.append(json.loads((run.stages["shared_hand"].path / "morphology.json")
                                .read_text()))
        # each task's own designed hand, for the joints per finger
        assert r["joints_single"] and len(r["joints_single"]) == len(r["joints_shared"])
    # one morphology: the same hand in every task's run
    first = Hand.from_dict(hands[0])
    for h in hands[1:]:
        for f, g in zip(first.fingers, Hand.from_dict(h).fingers):
            np.testing.assert_array_equal(f.lengths, g.lengths)
            np.testing.assert_array_equal(f.axes, g.axes)
            np.testing.assert_array_equal(f.base_pos, g.base_pos)
    assert doc["joints_shared"] == [f.dof for f in first.fingers]
    # the flipped box, the carried box and the turned sphere: valid plans with the one hand,
    # which the simulation executes
    for t in SET:
        assert rows[t]["whole_hand_valid"] and rows[t]["simulated_success"], rows[t]
    assert res.returncode == 0, res.stdout[-4000:] + res.stderr[-3000:]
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
    (["multitask=[translate,vertical_flip]", "profile.shared_design.keyframes=some"],
     "profile.shared_design.keyframes"),
    (["multitask=[translate,vertical_flip]", "profile.shared_design.keyframes=1"],
     "profile.shared_design.keyframes"),
    (["multitask=[translate,vertical_flip]", "profile.shared_design.iteration_scale=0"],
     "profile.shared_design.iteration_scale"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, args, key):
    res = multitask(*args, f"paths.outputs={tmp_path / 'out'}", timeout=120)
    assert_bad_input(res, key, tmp_path / "out")
