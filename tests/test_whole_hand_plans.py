"""Whole-hand plans of the acceptance tasks, on the designed hand and on reference hands:
the floating physics holds with the fingertips as the contacts, the fingertips are on the
contacts, nothing penetrates, joints and torques keep their limits, slip is reported. Checked
from the entry's files (the URDF-independent kinematics of morphology.json, coal, the arrays),
and executability (DESIGN 11) from pinocchio FK of the exported hand.urdf and coal at points
between the frames (tests/physics.py).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pipeline.app import compose_config
from pipeline.regress import BASELINES, catalogue
from pipeline.runner import prepare, run_pipeline
from stages.lib.floating_model.bars import CATALOGUE_ROLLING_MIN, CATALOGUE_VALID_MIN, ROLLING_SLIDE_MAX
from stages.lib.geometry import so3
from stages.lib.geometry.shapes import make_shape
from stages.lib.hands import collision as col
from stages.lib.hands.kinematics import finger_fk, point_jacobian, tip_point
from stages.lib.hands.morphology import Hand
from tests.mcap_check import read_messages, validate_mcap
from tests.physics import assert_executable, assert_plan_physics

pytestmark = pytest.mark.slow

#: the reference hands of the acceptance (the designed hand's plans are checked over the
#: whole catalogue below)
CASES = [("egg_rotate", "karlsruhe"), ("ball_rotate", "dlr2")]
#: a designed-hand task whose whole-hand plan is valid, for the files and the cache
VALID_TASK = "ball_rotate"


def run(outputs: Path, task: str, hand: str):
    cfg = compose_config([f"task={task}", f"hand={hand}", "profile=ci",
                          f"paths.outputs={outputs}"])
    return cfg, run_pipeline(cfg, prepare(cfg))


def load(entry: Path) -> tuple[dict, dict, dict, Hand]:
    with np.load(entry / "artifact.npz", allow_pickle=False) as z:
        a = {k: z[k] for k in z.files}
    meta = json.loads((entry / "meta.json").read_text())
    metrics = json.loads((entry / "metrics.json").read_text())
    morph = json.loads((entry / "morphology.json").read_text())
    return a, meta, metrics, Hand.from_dict(morph)


@pytest.mark.parametrize("task,hand", CASES, ids=[f"{t}-{h}" for t, h in CASES])
def test_whole_hand_plan_is_valid(catalogue_outputs, task, hand):
    cfg, result = run(catalogue_outputs, task, hand)
    rec = result.records["whole_hand"]
    assert rec.state in ("computed", "cached"), rec.reason
    a, meta, metrics, hnd = load(Path(rec.path))
    shape = make_shape(dict(cfg.object))
    assert_plan_physics(a, meta, shape)
    Rb = so3.to_matrix(np.asarray(meta["base_quat"]))
    bp = np.asarray(meta["base_pos"])
    q, u, foc = a["q"], a["fingertip_offset_local"], a["finger_of_contact"]
    act = a["contact_c"] > 0.5
    slices = hnd.q_slices()
    tau = np.zeros_like(q)
    for j, i in enumerate(foc):
        f, s = hnd.fingers[i], slices[i]
        st = finger_fk(f, q[:, s])
        p_palm = tip_point(st, u[:, j])
        p = p_palm @ Rb.T + bp
        # the fingertip point is the contact, and lies on the fingertip's surface
        d = np.linalg.norm(p - a["contact_pos_world"][:, j], axis=1)
        assert d[act[:, j]].max(initial=0.0) <= 1e-3
        assert np.abs(np.linalg.norm(u[:, j], axis=1) - f.tip_radius)[act[:, j]].max() <= 1e-3
        # the force is in the friction cone about the fingertip's normal too
        F = a["contact_force_world"][:, j]
        n_tip = np.einsum("tab,tb->ta", Rb @ st.R_tip, u[:, j]) / f.tip_radius
        n_tip /= np.linalg.norm(n_tip, axis=1, keepdims=True)
        fn = np.einsum("ta,ta->t", F, n_tip)
        ft = np.linalg.norm(F - fn[:, None] * n_tip, axis=1)
        mu = meta["contact_mu"][j]
        assert np.all(ft[act[:, j]] <= mu * fn[act[:, j]] + 1e-6)
        tau[:, s] += np.einsum("taj,ta->tj", point_jacobian(st, p_palm, f),
                               (F * act[:, j, None]) @ Rb)
    # joint limits and torque limits
    assert np.all(q >= hnd.q_min - 0.01) and np.all(q <= hnd.q_max + 0.01)
    assert np.all(np.abs(tau) <= hnd.tau_max[None, :] * (1 + 1e-9))
    assert np.allclose(tau, a["joint_torque"], atol=1e-9)
    # no penetration beyond 1 mm at any frame: hand against itself, the object, the palm
    # (the half-space behind it, on the side away from the object) and the table
    geom = col.object_geometry(shape)
    side = 1.0 if float(np.mean((a["object_pos"] - bp) @ Rb[:, 2])) >= 0 else -1.0
    fixed = [("palm", col.halfspace([0.0, 0.0, side], 0.0))]
    if cfg.task.table is not None:  # the world solid z <= h, in the palm frame
        fixed.append(("table", col.halfspace(Rb.T @ [0.0, 0.0, 1.0],
                                             float(cfg.task.table.height) - bp[2])))
    eye = col.transform(np.eye(3), np.zeros(3))
    for t in range(len(q)):
        bodies = col.hand_bodies(hnd, q[t])
        T_obj = col.transform(Rb.T @ so3.to_matrix(a["object_quat"][t]),
                              Rb.T @ (a["object_pos"][t] - bp))
        for k, A in enumerate(bodies):
            TA = col.transform(A.R, A.p)
            assert col.query(A.geom, TA, geom, T_obj).penetration <= 1e-3
            for name, g in fixed:
                if name == "palm" and col.starts_on_palm(hnd.fingers[A.finger], A.link):
                    continue  # links that start at a finger's base start on the palm
                assert col.query(A.geom, TA, g, eye).penetration <= 1e-3, (name, A.name, t)
            for B in bodies[k + 1:]:
                if B.finger != A.finger:
                    assert col.query(A.geom, TA, B.geom,
                                     col.transform(B.R, B.p)).penetration <= 1e-3
    assert metrics["valid"] is True and metrics["status"] == "ok"
    # the recovery named is the one taken: the second start exactly when it was used
    assert (metrics["start"] == "keyframe_branch") == metrics["recovery"].startswith(
        "keyframe_branch")
    assert set(metrics["recovery"].split(", ")) <= {"none", "keyframe_branch",
                                                   "without_stall_rule"}
    assert metrics["slip_object_total"] >= 0 and metrics["slip_finger_total"] >= 0
    assert_executable(Path(rec.path), a, meta, cfg)


def _check_designed(outputs: Path, task: str) -> tuple[str, str, list[float]]:
    """One catalogue task on the designed hand: ``("short", reason, [])`` for a whole-hand
    plan that failed (a shortfall its baseline must record), else ``("valid", "", true
    sliding per contact)`` after the independent physics and executability checks."""
    cfg, result = run(outputs, task, "designed")
    rec = result.records["whole_hand"]
    if rec.state not in ("computed", "cached"):
        return "short", rec.reason, []
    a, meta, metrics, hnd = load(Path(rec.path))
    assert_plan_physics(a, meta, make_shape(dict(cfg.object)))
    e = assert_executable(Path(rec.path), a, meta, cfg)
    grip_from_arrays(a, meta, metrics, float(cfg.stage.whole_hand.friction_margin),
                     float(cfg.stage.whole_hand.normal_min), hnd.tau_max)
    held_throughout(a)
    return "valid", "", list(e["sliding_per_contact"])


def held_throughout(a: dict) -> None:
    """From the arrays: once a finger touches the object, it stays on it until the last frame
    the hand holds it (no finger lets the object coast, the table's contacts aside)."""
    hand = ~a["contact_is_environment"].astype(bool)
    act = a["contact_c"][:, hand] > 0.5
    held = np.flatnonzero(act.any(axis=1))
    for j in range(act.shape[1]):
        on = np.flatnonzero(act[:, j])
        if len(on):
            span = act[on[0]:held[-1] + 1, j]
            assert span.all(), (j, np.flatnonzero(~span) + on[0])


def grip_from_arrays(a: dict, meta: dict, metrics: dict, margin: float, normal_min: float,
                     tau_max: np.ndarray) -> int:
    """The grip to spare, from the arrays alone: every frame the plan says keeps its margin
    has each active fingertip force within margin * mu of its cone (|f_t| <= margin mu f_n),
    pressing with at least normal_min, and joint torques within the grip's share of the
    drives (TORQUE_SHARE); the frames that do not are at most the ones the plan reports
    short (and its sliding steps, whose friction is kinetic). Returns those frames."""
    from stages.lib.whole_hand_model.plan import TORQUE_SHARE

    hand = ~a["contact_is_environment"].astype(bool)
    f = a["contact_force_world"][:, hand]
    n = a["contact_normal_world"][:, hand]  # outward
    act = a["contact_c"][:, hand] > 0.5
    mu = np.asarray(meta["contact_mu"], float)[hand]
    fn = -np.einsum("tja,tja->tj", f, n)
    ft = np.linalg.norm(f + fn[..., None] * n, axis=-1)
    # (to the conic solver's precision, a millionth as the balance's own bar)
    beyond = act & (ft > margin * mu[None] * fn + 1e-6 * (1.0 + fn))
    weak = act & (fn < normal_min * (1.0 - 1e-6))
    strong = np.abs(a["joint_torque"]) > TORQUE_SHARE * tau_max[None] * (1.0 + 1e-6)
    frames = int(((beyond | weak).any(axis=1) | strong.any(axis=1)).sum())
    allowed = metrics["friction_margin_short_frames"] + metrics["finger_slides"]
    assert frames <= allowed, (frames, metrics["friction_margin_short_frames"])
    assert metrics["hand_friction_ratio_max"] <= 1.0 + 1e-6
    return frames


def test_every_designed_hand_plan_is_executable(catalogue_outputs):
    """The catalogue on the designed hand: every valid whole-hand plan executable by the
    independent check, every other one a known shortfall that the baselines record (with
    its reason), and at least CATALOGUE_VALID_MIN valid plans of which CATALOGUE_ROLLING_MIN
    roll (true sliding under ROLLING_SLIDE_MAX per contact over the task). The tasks are
    checked two at a time, in processes of their own (the checks are CPU-bound)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    tasks = catalogue()
    with ProcessPoolExecutor(max_workers=2,
                             mp_context=multiprocessing.get_context("spawn")) as pool:
        checked = list(pool.map(_check_designed, [catalogue_outputs] * len(tasks), tasks))
    valid, rolling, short = [], [], []
    for task, (state, reason, sliding) in zip(tasks, checked):
        if state == "short":
            base = json.loads((BASELINES / f"{task}.json").read_text())
            assert base.get("states", {}).get("whole_hand") == "failed", (task, reason)
            short.append(task)
            continue
        valid.append(task)
        if max(sliding, default=0.0) < ROLLING_SLIDE_MAX:
            rolling.append(task)
    print(f"{len(valid)} of {len(valid) + len(short)} designed-hand plans valid, "
          f"{len(rolling)} rolling; short: {short}")
    assert len(valid) >= CATALOGUE_VALID_MIN, (valid, short)
    assert len(rolling) >= CATALOGUE_ROLLING_MIN and set(rolling) <= set(valid), rolling


def test_scene_has_link_frames_and_force_arrows(catalogue_outputs):
    _, result = run(catalogue_outputs, VALID_TASK, "designed")
    entry = Path(result.records["whole_hand"].path)
    msgs = read_messages(entry / "scene.mcap")
    kinds = {m[0] for m in msgs}
    assert kinds == {"foxglove.SceneUpdate", "foxglove.FrameTransforms", "foxglove.JointStates"}
    tf = [m[2] for m in msgs if m[0] == "foxglove.FrameTransforms"]
    scenes = [m[2] for m in msgs if m[0] == "foxglove.SceneUpdate"]
    T = len(np.load(entry / "artifact.npz")["t"])
    assert len(tf) == len(scenes) == T
    # the official schemas, and the URDF's tree (the entry's hand.urdf)
    assert validate_mcap(entry / "scene.mcap").topics == {"/scene": T, "/tf": T,
                                                          "/joint_states": T}
    children = {x["child_frame_id"] for x in tf[0]["transforms"]}
    links = {e["frame_id"] for e in scenes[0]["entities"]} - {"world"}
    assert links and links <= children
    assert any(e.get("arrows") for s in scenes for e in s["entities"])
    for name in ("joints.png", "forces_slip.png", "rolling.png", "hand.urdf", "hand.xml",
                 "morphology.json"):
        assert (entry / name).stat().st_size > 500


def test_unreachable_reference_hand_says_so(catalogue_outputs):
    _, result = run(catalogue_outputs, "sphere_translate", "karlsruhe")
    rec = result.records["reference_hand"]
    assert rec.state == "failed" and "cannot reach contact" in rec.reason
    assert result.records["whole_hand"].state == "skipped"


def test_a_second_run_finds_every_stage_cached(catalogue_outputs):
    _, first = run(catalogue_outputs, VALID_TASK, "designed")
    assert list(first.records) == ["motion", "contacts", "floating", "synthesis", "whole_hand",
                                   "grasp_quality", "simulate"]
    _, second = run(catalogue_outputs, VALID_TASK, "designed")
    assert all(r.state == "cached" for r in second.records.values())


def test_egg_on_the_karlsruhe_hand_rolls_as_hartls_kinematics_say(catalogue_outputs):
    """002's egg on the Karlsruhe hand: every contact, integrated by pure rolling (Härtl's
    eqs. 2.20-2.32, RK4) from the plan's first frame along the plan's object path, stays
    within 1 mm of the optimised fingertip contact and 2 degrees of the optimised joints; the
    figure of both is written."""
    from stages.lib.hands.rolling import integrate

    cfg, result = run(catalogue_outputs, "egg_rotate", "karlsruhe")
    rec = result.records["whole_hand"]
    assert rec.state in ("computed", "cached"), rec.reason
    entry = Path(rec.path)
    a, meta, metrics, hnd = load(entry)
    shape = make_shape(dict(cfg.object))
    bq = np.asarray(meta["base_quat"])
    Rb, bp = so3.to_matrix(bq), np.asarray(meta["base_pos"])
    p = (a["object_pos"] - bp) @ Rb
    quat = so3.mul(so3.conj(bq)[None], a["object_quat"])
    slices = hnd.q_slices()
    for j, i in enumerate(a["finger_of_contact"]):
        act = a["contact_c"][:, j] > 0.5
        assert act.all()  # the egg is held throughout
        f, s = hnd.fingers[i], slices[i]
        rolled = integrate(f, shape, a["q"][0, s], a["fingertip_offset_local"][0, j],
                           a["contact_pos_local"][0, j], a["t"], p, quat)
        tip = (a["fingertip_contact_world"][:, j] - bp) @ Rb
        assert np.linalg.norm(rolled.contact - tip, axis=1).max() <= 1e-3
        assert np.degrees(np.abs(rolled.q - a["q"][:, s])).max() <= 2.0
    assert metrics["rolling_check_tip_error_max"] <= 1e-3
    assert metrics["rolling_check_joint_error_max_deg"] <= 2.0
    assert (entry / "rolling.png").stat().st_size > 5000
