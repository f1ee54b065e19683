"""The robustness and refine stages end to end (``pipeline=robust``, profile=ci, a small
perturbation set): seeded and cached, judged on held-out draws that an outsider can rerun
from the artifacts, and a Dask worker killed mid-batch loses no trial."""
from __future__ import annotations

import os
import signal
import threading
import time

import numpy as np
import pytest
import yaml
from omegaconf import OmegaConf

from pipeline import api
from pipeline.cache import Entry
from stages.lib.hands.morphology import Hand
from stages.lib.physics import robust
from stages.lib.physics.perturb import n_links
from stages.lib.physics.search_space import put
from stages.lib.physics.trial import Setup, run_trial

ARGS = ["task=sphere_translate", "profile=ci", "pipeline=robust", "robustness.samples=2",
        "profile.refine.popsize=2"]


@pytest.fixture(scope="module")
def robust_run(tmp_path_factory, catalogue_outputs):
    """The robust DAG as a one-job sweep on the Dask launcher: the job's robustness and
    refine runs stay in the job's process. (The run, the arguments of a single run of
    the same config.)"""
    import subprocess

    from tests.conftest import REPO, pipeline_args

    out = tmp_path_factory.mktemp("robust")
    args = ARGS + [f"paths.outputs={out}", f"cache.dir={catalogue_outputs / 'cache'}"]
    sweep_args = pipeline_args(out, *args[:-2], f"cache.dir={catalogue_outputs / 'cache'}",
                               "hydra/launcher=dask", "hydra.launcher.n_workers=2",
                               "hydra.launcher.progress=false", fixture=False, flags=("-m",))
    res = subprocess.run(sweep_args, cwd=REPO, capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    (sweep,) = (out / "multirun").iterdir()
    log = (sweep / "0" / "app.log").read_text()
    run = api.load(sweep / "0" / "run")
    return run, args, log


def _setup(run) -> tuple[Setup, dict, dict]:
    cfg = OmegaConf.load(run.path / "config.yaml")
    node = lambda n: OmegaConf.to_container(n, resolve=True)  # noqa: E731
    where = run.stages["whole_hand"].path
    params = node(cfg.stage.simulate)
    setup = Setup.from_entry(node(cfg.task), node(cfg.object), params,
                             Entry("whole_hand", where.name, where))
    return setup, params, node(cfg.robustness)


def _same(a: dict, b: dict) -> None:
    keys = set(a) - {"seconds"}
    assert keys == set(b) - {"seconds"}
    for k in keys:
        assert a[k] == b[k] or (a[k] != a[k] and b[k] != b[k]), k  # nan == nan here


def test_a_refinement_is_seeded_cached_and_judged_on_held_out_draws(robust_run):
    run, args, log = robust_run
    # inside a sweep, in the job's own process
    assert "2 perturbed runs in this process, one after the other" in log, log[-2000:]
    assert ("on 2 draws (the hand too, each plan re-fitted), in this process, one after "
            "the other") in log, log[-2000:]
    rb, ref = run.stages["robustness"], run.stages["refine"]
    assert rb.ok and ref.ok, (rb.reason, ref.reason)
    m = ref.metrics
    # ci budget: 2 training draws, 2 candidates, 1 generation, plus the nominal settings;
    # a candidate hand whose re-fitted plan misses a bar runs no draw
    assert m["evaluations"] == 3
    # the training winner and the nominal settings on 2 validation draws, if it won
    validated = m["validation_cost_best"] == m["validation_cost_best"]
    assert m["runs"] == (3 - m["refits_invalid"]) * 2 + (2 * 2 if validated else 0) + 2
    assert m["improved"] == (validated and m["validation_cost_best"]
                             < m["validation_cost_nominal"])
    assert m["success_before"] == rb.metrics["success_rate"]
    assert m["cost_best"] <= m["cost_nominal"]
    h = ref.arrays()
    import json

    hand_dims = len(json.loads((ref.path / "meta.json").read_text())["hand_parameters"])
    assert hand_dims == 3 * (3 + 3 + 6 + 1)  # three 3-joint fingers, every quantity
    assert h["x"].shape == (2, 6 + hand_dims) and h["cost"].shape == (2,)
    assert h["hand_offsets"].shape == (2, hand_dims)
    assert int(h["refit_invalid"].sum()) == m["refits_invalid"]
    assert np.all((h["x"] >= 0) & (h["x"] <= 1))
    assert len(h["after_success"]) == 2
    for name in ("hand.urdf", "hand.xml", "morphology.json", "plan.npz", "history.png",
                 "before_after.png", "refined.yaml"):
        assert (ref.path / name).is_file(), name
    if not m["hand_changed"]:
        assert (ref.path / "hand.urdf").read_bytes() == (
            run.stages["whole_hand"].path / "hand.urdf").read_bytes()
    assert (rb.path / "robustness.png").is_file() and (rb.path / "runs.json").is_file()
    assert rb.metrics["samples"] == 2
    # the same seed again, outside a sweep (a local cluster of its own): the same result,
    # recomputed; then a cache hit
    again = api.run(args + ["force=[refine]"])
    assert again.stages["refine"].state == "computed"
    _same(again.stages["refine"].metrics, m)
    for k, v in again.stages["refine"].arrays().items():
        assert np.array_equal(v, h[k]), k
    assert api.run(args).stages["refine"].state == "cached"


def _refined_setup(run) -> tuple[Setup, dict, dict]:
    """The refined hand and its plan as an outsider finds them: the refine entry's
    morphology.json and plan.npz."""
    import json

    from pipeline.artifacts import load_arrays

    setup, params, rb = _setup(run)
    ref = run.stages["refine"].path
    hand = json.loads((ref / "morphology.json").read_text())
    return (Setup(setup.task, setup.obj, params, load_arrays(ref / "plan.npz"), hand,
                  setup.base_pos, setup.base_quat, setup.contact_mu), params, rb)


def test_the_refined_settings_rerun_outside_the_stage_give_its_held_out_verdict(robust_run):
    run = robust_run[0]
    ref = run.stages["refine"]
    setup, params, rb = _refined_setup(run)
    refined = yaml.safe_load((ref.path / "refined.yaml").read_text())
    flat = {k: v for k, v in ref.metrics.items() if k.startswith("refined.")}
    assert len(flat) == 6
    for key, v in flat.items():
        put(params, key[len("refined."):], v)
        node = refined
        for part in key[len("refined."):].split("."):
            node = node[part]
        assert node == pytest.approx(v, rel=1e-12)
    held = robust.perturbation_set(rb, n_links(Hand.from_dict(setup.hand)))
    out = run_trial(setup.with_params(params), held[0])
    h = ref.arrays()
    assert out["success"] == bool(h["after_success"][0])
    assert out["position_error_max"] == h["after_position_error_max"][0]
    assert out["orientation_error_max_deg"] == h["after_orientation_error_max_deg"][0]
    # and the nominal settings give the robustness stage's verdict on that draw
    nominal = run_trial(_setup(run)[0], held[0])
    assert nominal["position_error_max"] == run.stages["robustness"].arrays()[
        "position_error_max"][0]


def test_the_controller_is_not_told_the_draw(robust_run):
    """Under a heavier, slipperier draw the scene has the draw's mass and friction, while the
    controller's object feedback keeps the nominal mass in its gains."""
    from dataclasses import replace

    from stages.lib.physics.trial import execute, object_model

    setup, params, rb = _setup(robust_run[0])
    p = replace(robust.perturbation_set(rb, n_links(Hand.from_dict(setup.hand)))[0],
                mass_scale=1.2, friction_scale=0.7)
    _, sim, _, scene, ctl = execute(setup, p)
    mass = object_model(setup.obj).mass
    assert scene.model.body_mass[scene.object_body] == pytest.approx(1.2 * mass)
    assert scene.model.geom_friction[scene.object_geom, 0] == pytest.approx(
        0.7 * float(setup.task["mu"]))
    omega = float(params["track"]["object_feedback"]["omega"])
    assert ctl.feedback.K[:3] == pytest.approx(mass * omega**2)
    assert np.isfinite(sim["object_pos"]).all()


def test_a_worker_killed_during_a_batch_loses_no_trial(robust_run):
    import distributed

    from stages.lib.physics.evaluate import trials

    run = robust_run[0]
    setup, params, rb = _setup(run)
    held = robust.perturbation_set(rb, n_links(Hand.from_dict(setup.hand)))
    expect = run.stages["robustness"].arrays()["position_error_max"]
    draws = held * 2  # two trials per worker: one of them running when its worker dies
    with trials(setup, {"workers": 2}) as evaluate:
        client = distributed.get_client()
        pids = client.run(os.getpid)
        result: dict = {}
        worker = threading.Thread(target=lambda: result.update(
            outs=evaluate([params] * len(draws), draws)))
        worker.start()
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            busy = [w for w, tasks in client.processing().items() if tasks]
            if len(busy) == 2:
                break
            time.sleep(0.05)
        assert len(busy) == 2, "the batch never occupied both workers"
        time.sleep(0.5)
        victim = busy[0]
        os.kill(pids[victim], signal.SIGKILL)
        worker.join(timeout=120)
        assert not worker.is_alive()
        assert victim not in client.scheduler_info()["workers"]
    outs = result["outs"]
    assert [o["position_error_max"] for o in outs] == list(expect) * 2



def test_a_small_batch_runs_on_forked_processes_with_the_in_process_results(robust_run):
    from stages.lib.physics.evaluate import Forked, InProcess, can_fork, trials

    if not can_fork():
        pytest.skip("this system does not fork")
    setup, params, rb = _setup(robust_run[0])
    held = robust.perturbation_set(rb, n_links(Hand.from_dict(setup.hand)))
    draws = held + held[:1]  # three trials over two processes: one gets two
    with trials(setup, {"workers": 2}, small=True) as evaluate:
        assert isinstance(evaluate, Forked) and "forked" in evaluate.where
        forked = evaluate([params] * len(draws), draws)
    with trials(setup, {"workers": 1}, small=True) as evaluate:
        assert isinstance(evaluate, InProcess)
        here = evaluate([params] * len(draws), draws)
    assert len(forked) == len(here) == 3
    for a, b in zip(forked, here):
        _same(a, b)
    _same(forked[0], forked[2])


def test_a_changed_hand_gets_the_plan_re_fitted_and_an_outsider_finds_it_executable(
        robust_run, tmp_path):
    """Every link of the designed hand 0.6 mm longer: the plan re-fitted to it (warm from the
    designed plan) is valid, differs from the designed plan, and holds DESIGN 11's bars when
    checked from the exported URDF and the plan's arrays alone (pinocchio FK, coal)."""
    import json

    from stages.lib.hands import export
    from stages.lib.hands.variation import Bounds, HandSpace
    from stages.lib.physics.candidates import refit_setup
    from tests.physics import (TIP_TOL, assert_executability_bars, make_shape,
                               whole_hand_executability)

    run = robust_run[0]
    setup, params, _ = _setup(run)
    cfg = OmegaConf.load(run.path / "config.yaml")
    node = lambda n: OmegaConf.to_container(n, resolve=True)  # noqa: E731
    hand = Hand.from_dict(setup.hand)
    space = HandSpace(hand, Bounds(link_length=0.003))
    x = np.full(space.dim, 0.6)  # +0.6 mm on every link
    changed = space.hand_at(x)
    goals = run.stages["motion"].arrays()
    refitted, why = refit_setup(setup, goals, node(cfg.stage.floating),
                                node(cfg.stage.whole_hand), changed.to_dict(), 60)
    assert refitted is not None, why
    assert refitted.hand == changed.to_dict()
    assert not np.allclose(refitted.plan["q"], setup.plan["q"])
    export.write(changed, tmp_path)
    (tmp_path / "morphology.json").write_text(json.dumps(
        {**changed.to_dict(), "base_pos": setup.base_pos.tolist(),
         "base_quat": setup.base_quat.tolist()}))
    meta = {"base_pos": setup.base_pos.tolist(), "base_quat": setup.base_quat.tolist(),
            "contact_mu": setup.contact_mu}
    e = whole_hand_executability(tmp_path, refitted.plan, meta, make_shape(node(cfg.object)),
                                 None)
    assert_executability_bars(e)
    # and the designed plan on the changed hand is not: its fingertips miss the contacts
    e0 = whole_hand_executability(tmp_path, setup.plan, meta, make_shape(node(cfg.object)),
                                  None)
    assert e0["tip_contact_distance_max"] > TIP_TOL, e0


def test_a_task_with_automatic_contacts_is_refined_with_the_contacts_the_stage_chose(
        catalogue_outputs, tmp_path):
    """A re-fit builds the plan's model from the task's contacts: with ``contacts: auto`` they
    are the contacts stage's, not the word auto."""
    run = api.run(["task=cone_lift_turn", "profile=ci", "pipeline=robust",
                   "robustness.samples=2", "profile.refine.popsize=2",
                   f"paths.outputs={tmp_path}", f"cache.dir={catalogue_outputs / 'cache'}"])
    ref = run.stages["refine"]
    assert ref.ok, ref.reason
    assert ref.metrics["evaluations"] == 3


def test_the_refined_hand_is_the_one_exported_for_the_workshop(robust_run):
    """``pipeline=refine_fabricate``: the fabricate stage builds the refine stage's hand
    (its URDF the export is checked against), sized by runs of its own plan with the refined
    settings; the refinement itself comes from the cache."""
    run, args, _ = robust_run
    args = [a if not a.startswith("pipeline=") else "pipeline=refine_fabricate" for a in args]
    fab_run = api.run(args)
    assert fab_run.stages["refine"].state == "cached"
    fab = fab_run.stages["fabricate"]
    assert fab.ok, fab.reason
    cfg = OmegaConf.load(run.path / "config.yaml")
    assert fab.metrics["refined"] is True
    assert fab.metrics["matches_model"] is True
    assert fab.metrics["simulated_runs"] == 1 + int(cfg.profile.simulate.perturbed)


def test_a_design_reads_the_refined_hand_plan_and_settings(robust_run, tmp_path):
    """The fabricate stage's view of its input: with a refine entry, the hand's files, the
    plan and the controller's settings are the refinement's; the mounting is the plan's."""
    import json
    import shutil

    from pipeline.artifacts import save_arrays
    from stages.fabricate.stage import Design
    from stages.lib.hands.variation import Bounds, HandSpace

    run = robust_run[0]
    where = run.stages["whole_hand"].path
    wh = Entry("whole_hand", where.name, where)
    ref = tmp_path / "refine"
    shutil.copytree(run.stages["refine"].path, ref)
    hand = Hand.from_dict(json.loads(wh.file("morphology.json").read_text()))
    space = HandSpace(hand, Bounds(link_length=0.003))
    changed = space.hand_at(np.full(space.dim, 0.7))
    (ref / "morphology.json").write_text(json.dumps(changed.to_dict()))
    q = wh.arrays()["q"] + 0.01
    save_arrays(ref / "plan.npz", {**wh.arrays(), "q": q})
    (ref / "refined.yaml").write_text("# a comment\ntrack:\n  kp: 12.5\n")

    d = Design(wh, Entry("refine", "k", ref))
    assert d.refined
    assert json.loads(d.file("morphology.json").read_text()) == changed.to_dict()
    assert np.array_equal(d.arrays()["q"], q)
    assert d.meta == wh.meta
    node = OmegaConf.create({"track": {"kp": 3.0, "kd": 0.2}, "controller": "track"})
    s = OmegaConf.to_container(d.settings(node))
    assert s == {"track": {"kp": 12.5, "kd": 0.2}, "controller": "track"}
    plain = Design(wh)
    assert not plain.refined and plain.file("hand.urdf") == wh.file("hand.urdf")
    assert OmegaConf.to_container(plain.settings(node)) == OmegaConf.to_container(node)
