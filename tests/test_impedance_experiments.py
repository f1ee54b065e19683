"""Wimböck et al.'s two step experiments and the finger-lift run, on the DLR Hand II with the
ball of their paper, under the object impedance controller with their Table I gains
(catalogue tasks impedance_rotation_step and impedance_translation_step, profile=ci).

The step response is recomputed from the artifacts by code of its own: the simulated joint
angles through pinocchio's forward kinematics of the exported hand.urdf give the fingertips,
and the virtual object frame is built from them by the paper's eqs. 2-4, written out here.
The object's own pose comes from sim.npz."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from pipeline.app import compose_config
from pipeline.runner import prepare, run_pipeline
from stages.lib.geometry import so3

from tests.physics import urdf_hand

pytestmark = pytest.mark.slow

pytest.importorskip("mujoco")

XI = 0.7
#: the second-order prediction for xi = 0.7 (about 4.6 %)
OVERSHOOT = math.exp(-math.pi * XI / math.sqrt(1 - XI * XI))


def run(outputs: Path, task: str, *extra: str, judged: bool = True
        ) -> tuple[dict, dict, Path, Path]:
    """The simulate entry's arrays and metrics, its folder and the whole-hand entry's. With
    ``judged`` false, a run the stage calls a shortfall is read from its failed folder."""
    cfg = compose_config([f"task={task}", "profile=ci", f"paths.outputs={outputs}", *extra])
    result = run_pipeline(cfg, prepare(cfg))
    rec = result.records["simulate"]
    assert rec.state in (("computed", "cached") if judged else
                         ("computed", "cached", "failed")), rec.reason
    assert rec.path
    entry = Path(rec.path)
    with np.load(entry / "artifact.npz", allow_pickle=False) as z:
        sim = {k: z[k] for k in z.files}
    return sim, json.loads((entry / "metrics.json").read_text()), entry, Path(
        result.records["whole_hand"].path)


def fingertips(plan_entry: Path, q: np.ndarray) -> np.ndarray:
    """(K, 4, 3) world fingertip centres at the simulated coordinates q (K, nq)."""
    import pinocchio as pin

    hand = urdf_hand(plan_entry)
    model, data = hand["model"], hand["model"].createData()
    meta = json.loads((plan_entry / "meta.json").read_text())
    R0 = so3.to_matrix(np.asarray(meta["base_quat"], float))
    p0 = np.asarray(meta["base_pos"], float)
    names = ["thumb_tip", "fore_tip", "middle_tip", "ring_tip"]
    ids = [model.getFrameId(n) for n in names]
    out = np.zeros((len(q), 4, 3))
    for k, qk in enumerate(q):
        pin.framesForwardKinematics(model, data, hand["drive"] @ qk)
        out[k] = [p0 + R0 @ data.oMf[i].translation for i in ids]
    return out


def papers_frame(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eqs. 2-4 for four fingertips: origin (K, 3) and rotation (K, 3, 3)."""
    d13, d24 = x[:, 0] - x[:, 2], x[:, 1] - x[:, 3]
    r1 = (d13 / np.linalg.norm(d13, axis=1, keepdims=True)
          + d24 / np.linalg.norm(d24, axis=1, keepdims=True))
    r1 /= np.linalg.norm(r1, axis=1, keepdims=True)
    r3 = np.cross(d13, d24)
    r3 /= np.linalg.norm(r3, axis=1, keepdims=True)
    return x.mean(axis=1), np.stack([r1, np.cross(r3, r1), r3], axis=2)


def measured(t: np.ndarray, y: np.ndarray, target: float, at: float) -> tuple[float, float]:
    after = t >= at
    return (max(float(y[after].max()) - target, 0.0) / target,
            abs(float(y[-1]) - target) / target)


def test_rotation_step_settles_with_the_second_order_overshoot(catalogue_outputs):
    sim, metrics, entry, plan = run(catalogue_outputs, "impedance_rotation_step")
    assert metrics["controller"] == "object_impedance" and metrics["success"]
    assert not metrics["dropped"]
    t = sim["t"]
    pos, R = papers_frame(fingertips(plan, sim["q"]))
    k0 = int(np.searchsorted(t, 0.01) - 1)
    rel = np.einsum("ji,kjl->kil", R[k0], R)  # R(step)^T R(t)
    angle = np.arctan2(rel[:, 1, 0], rel[:, 0, 0])  # about the frame's z
    over, final = measured(t, angle, 0.6, 0.01)
    assert final <= 0.05
    assert abs(over - OVERSHOOT) <= 0.03
    # the stage's own figures say the same
    assert metrics["step_overshoot"] == pytest.approx(over, abs=2e-3)
    assert metrics["step_final_error"] == pytest.approx(final, abs=2e-3)
    # the ball is held: never more than 20 mm below where it started
    assert (sim["object_pos"][0, 2] - sim["object_pos"][:, 2]).max() < 0.02
    assert (entry / "impedance.png").stat().st_size > 0


def test_translation_step_settles_with_the_second_order_overshoot(catalogue_outputs):
    sim, metrics, entry, plan = run(catalogue_outputs, "impedance_translation_step")
    assert metrics["success"] and not metrics["dropped"]
    t = sim["t"]
    pos, _ = papers_frame(fingertips(plan, sim["q"]))
    k0 = int(np.searchsorted(t, 0.01) - 1)
    moved = (pos - pos[k0]) @ np.array([1.0, 0.0, 0.0])
    over, final = measured(t, moved, 0.06, 0.01)
    assert final <= 0.05
    assert abs(over - OVERSHOOT) <= 0.03
    # the ball goes with the fingers
    ball = sim["object_pos"][-1] - sim["object_pos"][k0]
    assert ball[0] == pytest.approx(0.06, abs=0.01)


def test_a_finger_lifted_off_during_the_hold_leaves_the_object_held(catalogue_outputs):
    lift = {"finger": 2, "start": 0.2, "end": 0.7, "distance": 0.02}
    sim, metrics, entry, plan = run(
        catalogue_outputs, "impedance_rotation_step", "stage.simulate.object_impedance.step=null",
        "stage.simulate.object_impedance.lift={finger: 2, start: 0.2, end: 0.7, "
        "distance: 0.02}", judged=False)
    t = sim["t"]
    force = np.linalg.norm(sim["finger_force"], axis=2)
    lifted = (t >= lift["start"] + 0.1) & (t < lift["end"])
    assert np.all(force[lifted, 2] == 0.0)  # the middle finger is off the object
    assert np.all(force[lifted][:, [0, 1, 3]] > 0.1)  # the other three hold it
    assert np.all(force[t < lift["start"], 2] > 0.1)  # and it held it before
    drift = np.linalg.norm(sim["object_pos"] - sim["object_pos"][0], axis=1)
    assert drift.max() <= 0.010
    assert not metrics["dropped"]
    # the ball turns in the three remaining fingertips (point contacts have no torsional
    # friction): the stage reports that as the run's shortfall, not as a drop
    assert metrics["success"] == (metrics["orientation_error_max_deg"] <= 15.0
                                  and metrics["orientation_error_final_deg"] <= 5.0
                                  and metrics["position_error_final"] <= 5e-3)
