"""The ``simulate`` stage end to end under profile=ci: the whole-hand plan of a catalogue task
run in MuJoCo under the track controller, judged from its artifacts by code of its own (the
object's error against the whole-hand plan, recomputed from sim.npz), with the scene, the
figure and the replay written."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pipeline.app import compose_config
from pipeline.runner import prepare, run_pipeline
from tests.mcap_check import validate_mcap

pytestmark = pytest.mark.slow

mujoco = pytest.importorskip("mujoco")


def arrays(entry: Path) -> dict:
    with np.load(entry / "artifact.npz", allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def assert_rendered(entry: Path, metrics: dict, t_end: float) -> None:
    """MuJoCo's pictures of the run: a still, and an animation that plays (its frames
    change from the first to the last, over the run's duration)."""
    from PIL import Image, ImageChops

    assert metrics["rendered"] is True
    with Image.open(entry / "render.png") as still:
        assert still.size == (320, 240) and still.getextrema() != ((0, 0),) * 3
    with Image.open(entry / "run.webp") as anim:
        assert anim.n_frames == metrics["animation_frames"] > 10
        anim.load()
        first = anim.convert("RGB")
        total = 0.0
        for k in range(anim.n_frames):
            anim.seek(k)
            anim.load()  # a frame's timing is read with its data
            total += anim.info["duration"] / 1000.0
        last = anim.convert("RGB")
    assert ImageChops.difference(first, last).getbbox() is not None
    assert total == pytest.approx(t_end, rel=0.1)


@pytest.mark.parametrize("task,hand", [
    pytest.param("ball_rotate", "designed", marks=pytest.mark.smoke), ("egg_rotate", "karlsruhe")])
def test_simulated_run_follows_the_plan_and_says_so_in_its_artifacts(catalogue_outputs, task,
                                                                      hand):
    cfg = compose_config([f"task={task}", f"hand={hand}", "profile=ci",
                          f"paths.outputs={catalogue_outputs}"])
    result = run_pipeline(cfg, prepare(cfg))
    rec = result.records["simulate"]
    assert rec.state in ("computed", "cached"), rec.reason
    entry, plan_entry = Path(rec.path), Path(result.records["whole_hand"].path)
    sim, plan = arrays(entry), arrays(plan_entry)
    metrics = json.loads((entry / "metrics.json").read_text())
    assert metrics["success"] and metrics["controller"] == "track"
    assert metrics["rest_hand_contacts"] == 0
    assert_rendered(entry, metrics, t_end=float(sim["t"][-1] - sim["t"][0]))
    # the object's error against the plan, recomputed: positions linear in time, the
    # orientation by scipy's slerp between the plan's frames
    from scipy.spatial.transform import Rotation, Slerp

    t = sim["t"]
    ref = np.stack([np.interp(t, plan["t"], plan["object_pos"][:, a]) for a in range(3)], 1)
    err = np.linalg.norm(sim["object_pos"] - ref, axis=1)
    assert err.max() == pytest.approx(metrics["position_error_max"], rel=1e-6, abs=1e-9)
    assert err[-1] <= 5e-3 and err.max() <= 15e-3
    assert np.isclose(t[-1], plan["t"][-1])
    ref_rot = Slerp(plan["t"], Rotation.from_quat(plan["object_quat"]))(t)
    rot = np.degrees((Rotation.from_quat(sim["object_quat"]) * ref_rot.inv()).magnitude())
    assert rot.max() == pytest.approx(metrics["orientation_error_max_deg"], rel=1e-4, abs=1e-6)
    assert rot[-1] <= 5.0 and rot.max() <= 15.0
    # a finger holds the object at every record once the contacts have closed (the plan's
    # fingertips start a fraction of a millimetre off the surface), within the drives' torques
    held = np.linalg.norm(sim["finger_force"], axis=2).max(axis=1) > 0.0
    assert held[t >= t[0] + 0.05].all()
    meta = json.loads((entry / "meta.json").read_text())
    assert sim["q"].shape[1] == len(meta["coordinates"])
    assert metrics["torque_ratio_max"] <= 1.0
    # the scene a user opens, the figure, and the replay with the joint states
    model = mujoco.MjModel.from_xml_path(str(entry / "scene.xml"))
    assert model.nu == sim["q"].shape[1]
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert (entry / "tracking.png").stat().st_size > 10_000
    topics = validate_mcap(entry / "scene.mcap").topics
    assert set(topics) == {"/scene", "/tf", "/joint_states"}
    # beside the nominal run, the first draws of the robustness group's held-out set, run
    # with the same controller: their verdicts and the success rate from them
    from omegaconf import OmegaConf

    from stages.lib.hands.morphology import Hand
    from stages.lib.physics import robust
    from stages.lib.physics.perturb import n_links

    runs = json.loads((entry / "perturbed.json").read_text())["runs"]
    assert len(runs) == metrics["perturbed_samples"] == cfg.profile.simulate.perturbed == 8
    assert metrics["success_rate"] == pytest.approx(np.mean([r["success"] for r in runs]))
    assert metrics["perturbed_failures"] == sum(not r["success"] for r in runs)
    held_out = robust.perturbation_set(OmegaConf.to_container(cfg.robustness, resolve=True),
                                       n_links(Hand.from_dict(json.loads(
                                           (plan_entry / "morphology.json").read_text()))))
    hand = Hand.from_dict(json.loads((plan_entry / "morphology.json").read_text()))
    for r, p in zip(runs, held_out):
        assert r["perturbation"] == pytest.approx(p.axis_values())
        # each run's drives: a peak per coordinate, within what the drives can give (the
        # torque actuators' range); the nominal run's peaks from its own record
        assert len(r["torque_peak"]) == len(r["speed_peak"]) == hand.nq
        assert np.all(np.asarray(r["torque_peak"]) <= hand.tau_max * (1 + 1e-9))
        assert np.all(np.asarray(r["speed_peak"]) >= 0.0)
    failed = [r["cause"] for r in runs if not r["success"]]
    assert (metrics["perturbed_worst_cause"] in failed) if failed else \
        metrics["perturbed_worst_cause"] == ""
    assert 0.0 < metrics["trial_seconds"] < metrics["seconds"]
    # and the run report shows it among the simulation's key metrics
    import re

    page = (Path(result.run_dir) / "report.html").read_text()
    section = page[page.index('id="stage-simulate"'):]
    assert re.search(r"<th>success_rate</th><td[^>]*>", section)
