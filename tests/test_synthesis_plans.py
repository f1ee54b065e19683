"""Designed hands track the floating plan's contacts, do not penetrate, keep their joint
limits, can produce the planned forces, and their URDF reproduces the stage's fingertips;
checked here from the entry's files."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pipeline.app import compose_config
from pipeline.cache import Entry
from pipeline.runner import prepare, run_pipeline
from stages.lib.hands.kinematics import finger_fk, point_jacobian, tip_point
from stages.lib.hands.morphology import Hand

pytestmark = pytest.mark.slow

TASKS = ["translate", "vertical_flip", "rotate_180", "draw_triangle", "sphere_rotate"]
LAM = 1e-3


@pytest.fixture
def outputs(catalogue_outputs) -> Path:
    return catalogue_outputs


def run(outputs: Path, task: str, *overrides: str):
    cfg = compose_config([f"task={task}", "profile=ci", "until=synthesis",
                          f"paths.outputs={outputs}", *overrides])
    return cfg, run_pipeline(cfg, prepare(cfg))


@pytest.mark.parametrize("task", TASKS)
def test_designed_hand_is_valid(outputs, task):
    import pinocchio as pin

    from stages.lib.mechanism.solve import max_penetration, obstacles, plan_in_palm
    from stages.lib.tasks.model import ObjectModel, base_pose

    cfg, result = run(outputs, task)
    rec = result.records["synthesis"]
    assert rec.state in ("computed", "cached"), rec.reason
    entry = Path(rec.path)
    hand = Hand.from_dict(json.loads((entry / "morphology.json").read_text()))
    with np.load(entry / "artifact.npz", allow_pickle=False) as z:
        a = {k: z[k] for k in z.files}
    q, u = a["q"], a["fingertip_offset_local"]
    act = a["contact_c"] > 0.5
    # tracking of active contacts at every keyframe
    for i, (f, s) in enumerate(zip(hand.fingers, hand.q_slices())):
        st = finger_fk(f, q[:, s])
        p = tip_point(st, u[:, i])
        err = np.linalg.norm(p - a["target_contact_palm"][:, i], axis=1)
        assert err[act[:, i]].max(initial=0.0) <= 2e-3
        # controllability: the planned force lies in the range of the contact Jacobian
        J = point_jacobian(st, p, f)
        F = a["contact_force_palm"][:, i]
        M = np.einsum("bai,baj->bij", J, J) + LAM**2 * np.eye(f.dof)
        alpha = np.linalg.solve(M, np.einsum("bai,ba->bi", J, F)[..., None])[..., 0]
        left = np.linalg.norm(F - np.einsum("bai,bi->ba", J, alpha), axis=1)
        norm = np.linalg.norm(F, axis=1)
        use = act[:, i] & (norm > 1e-9)
        assert np.all(left[use] <= 0.05 * norm[use])
    # joint limits
    assert np.all(q >= hand.q_min - 0.01) and np.all(q <= hand.q_max + 0.01)
    # no penetration beyond 1 mm (coal), against the object, palm, table and other fingers
    floating = Entry("floating", "", Path(result.records["floating"].path))
    base_p, base_q = base_pose(dict(cfg.task.base))
    P = plan_in_palm(floating.arrays(), base_p, base_q, a["keyframe_index"])
    shape = ObjectModel.from_config(dict(cfg.object)).shape
    table = dict(cfg.task.table) if cfg.task.table is not None else None
    assert max_penetration(hand, q, obstacles(P, shape, table)) <= 1e-3
    # the URDF reproduces the stage's fingertip centres
    model = pin.buildModelFromUrdf(str(entry / "hand.urdf"))
    data = model.createData()
    idx = [model.joints[model.getJointId(f"{f.name}_j{j}")].idx_q
           for f in hand.fingers for j in range(f.joints)]
    for k in range(len(q)):
        qq = np.zeros(model.nq)
        qq[idx] = q[k]
        pin.forwardKinematics(model, data, qq)
        pin.updateFramePlacements(model, data)
        for i, f in enumerate(hand.fingers):
            tip = data.oMf[model.getFrameId(f"{f.name}_tip")].translation
            assert np.linalg.norm(tip - a["fingertip_centre_palm"][k, i]) <= 1e-6
    for name in ("hand.xml", "keyframes.png", "scene.mcap", "attempts.json"):
        assert (entry / name).stat().st_size > 100
    # the keyframes as MuJoCo renders them, rows of six beside the stick figures
    from PIL import Image

    metrics = json.loads((entry / "metrics.json").read_text())
    assert metrics["keyframes_rendered"] is True
    k = len(q)
    with Image.open(entry / "keyframes_render.png") as im:
        assert im.size == (240 * min(6, k), 200 * -(-k // 6))


def test_a_synthesis_weight_sweep_reuses_the_floating_entry(outputs):
    _, first = run(outputs, "sphere_rotate", "stage.synthesis.weights.torque=2.0e-3")
    _, second = run(outputs, "sphere_rotate", "stage.synthesis.weights.torque=3.0e-3")
    assert second.records["floating"].state == "cached"
    assert second.records["floating"].key == first.records["floating"].key
    assert second.records["synthesis"].state in ("computed", "failed")
    assert second.records["synthesis"].key != first.records["synthesis"].key
