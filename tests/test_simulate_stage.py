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
from stages.viz.scene import read_messages

pytestmark = pytest.mark.slow

mujoco = pytest.importorskip("mujoco")


def arrays(entry: Path) -> dict:
    with np.load(entry / "artifact.npz", allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def quat_angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The angle of the rotation between unit quaternions (x, y, z, w), row by row."""
    d = np.abs(np.einsum("ta,ta->t", a, b))
    return np.degrees(2.0 * np.arccos(np.clip(d, -1.0, 1.0)))


@pytest.mark.parametrize("task,hand", [("ball_rotate", "designed"), ("egg_rotate", "karlsruhe")])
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
    # the object's error against the plan, recomputed: positions linear, the orientation
    # compared with the plan's nearest earlier frame and the next, the smaller taken as
    # the slerp lies between them
    t = sim["t"]
    ref = np.stack([np.interp(t, plan["t"], plan["object_pos"][:, a]) for a in range(3)], 1)
    err = np.linalg.norm(sim["object_pos"] - ref, axis=1)
    assert err.max() == pytest.approx(metrics["position_error_max"], rel=1e-6, abs=1e-9)
    assert err[-1] <= 5e-3 and err.max() <= 15e-3
    assert np.isclose(t[-1], plan["t"][-1])
    k = np.clip(np.searchsorted(plan["t"], t, side="right") - 1, 0, len(plan["t"]) - 1)
    rot = np.minimum(quat_angle_deg(sim["object_quat"], plan["object_quat"][k]),
                     quat_angle_deg(sim["object_quat"],
                                    plan["object_quat"][np.minimum(k + 1, len(k) - 1)]))
    assert rot.max() <= metrics["orientation_error_max_deg"] + 1e-6
    assert quat_angle_deg(sim["object_quat"][-1:], plan["object_quat"][-1:])[0] <= 5.0
    # the fingers hold the object throughout, within the drives' torques
    assert np.linalg.norm(sim["finger_force"], axis=2).max(axis=1).min() > 0.0
    meta = json.loads((entry / "meta.json").read_text())
    assert sim["q"].shape[1] == len(meta["coordinates"])
    assert metrics["torque_ratio_max"] <= 1.0
    # the scene a user opens, the figure, and the replay with the joint states
    model = mujoco.MjModel.from_xml_path(str(entry / "scene.xml"))
    assert model.nu == sim["q"].shape[1]
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert (entry / "tracking.png").stat().st_size > 10_000
    topics = {topic for _, topic, _ in read_messages(entry / "scene.mcap")}
    assert {"/scene", "/tf", "/joint_states"} <= topics
