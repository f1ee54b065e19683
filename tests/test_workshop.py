"""Every designed hand of the catalogue exported for the workshop (``pipeline=fabricate``,
profile=ci, on the regression's cache), and the export checked from its files by code of
its own: open3d for closed, manifold solids and their volumes, pinocchio's forward kinematics
of the whole-hand stage's URDF for the assembled parts' frames (each part's placement
recovered from its two STL files by scipy), the bill of materials against the plan's and the
simulation's arrays."""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from pipeline.app import compose_config
from pipeline.regress import BASELINES, catalogue
from pipeline.runner import prepare, run_pipeline

pytestmark = pytest.mark.slow


def _corners(path: Path) -> np.ndarray:
    data = path.read_bytes()
    n = int(np.frombuffer(data, "<u4", 1, 80)[0])
    rec = np.frombuffer(data, np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]),
                        n, 84)
    return rec["v"].reshape(-1, 3).astype(float) * 1e-3


def _check(outputs: Path, task: str) -> tuple[str, str, dict]:
    import open3d as o3d
    import pinocchio as pin
    from scipy.spatial.transform import Rotation

    cfg = compose_config([f"task={task}", "pipeline=fabricate", "profile=ci",
                          f"paths.outputs={outputs}"])
    if cfg.hand.kind != "designed":
        return "reference", "", {}
    result = run_pipeline(cfg, prepare(cfg))
    plan_rec = result.records["whole_hand"]
    if plan_rec.state not in ("computed", "cached"):
        return "short", plan_rec.reason, {}
    rec = result.records["fabricate"]
    assert rec.state in ("computed", "cached"), (task, rec.reason)
    out, plan_dir = Path(rec.path), Path(plan_rec.path)
    morph = json.loads((plan_dir / "morphology.json").read_text())
    with np.load(plan_dir / "artifact.npz") as z:
        q0, t, q, tau = z["q"][0], z["t"], z["q"], z["joint_torque"]
    # the URDF at the plan's first frame, joint by joint (couplings as the morphology says)
    model = pin.buildModelFromUrdf(str(plan_dir / "hand.urdf"))
    data = model.createData()
    qp = pin.neutral(model)
    k = 0
    for f in morph["fingers"]:
        n_dof = 1 + max(f.get("source") or [len(f["axes"]) - 1])
        src = f.get("source") or list(range(len(f["axes"])))
        ratio = f.get("ratio") or [1.0] * len(f["axes"])
        for i in range(len(f["axes"])):
            qp[model.joints[model.getJointId(f"{f['name']}_j{i}")].idx_q] = \
                ratio[i] * q0[k + src[i]]
        k += n_dof
    pin.framesForwardKinematics(model, data, qp)
    frame_err, volume = 0.0, 0.0
    parts = sorted((out / "parts").glob("*.stl"))
    assert len(parts) == 1 + sum(len(f["axes"]) for f in morph["fingers"])
    for local in parts:
        placed = out / "assembly" / local.name
        mesh = o3d.io.read_triangle_mesh(str(placed))
        mesh.remove_duplicated_vertices()
        # closed: every edge of exactly two triangles, no boundary, one side out (open3d's
        # is_watertight also tests for self-intersection, and flags the micron slivers
        # where two booleans' facets meet, which a slicer merges)
        assert mesh.is_edge_manifold(allow_boundary_edges=False), (task, local.name)
        assert mesh.is_vertex_manifold() and mesh.is_orientable(), (task, local.name)
        # the enclosed volume: signed tetrahedra from the origin (divergence theorem)
        tri = np.asarray(mesh.vertices)[np.asarray(mesh.triangles)]
        volume += np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6e9
        a, b = _corners(local), _corners(placed)
        rot, _ = Rotation.align_vectors(b - b.mean(0), a - a.mean(0))
        origin = b.mean(0) - rot.apply(a.mean(0))
        ref = data.oMf[model.getFrameId(local.stem)]
        frame_err = max(frame_err, float(np.linalg.norm(origin - ref.translation)))
        assert np.allclose(rot.as_matrix(), ref.rotation, atol=1e-5), (task, local.name)
    rows = list(csv.DictReader(open(out / "bom.csv")))
    hardware = sum(float(r["mass_g"]) * 1e-3 for r in rows if r["kind"] == "hardware")
    mass = volume * float(morph["density"]) + hardware
    mass_urdf = sum(I.mass for I in model.inertias)
    # the drives: 1.5 times the plan's and (where the simulation stands) the nominal run's
    # peaks, each covered by its servo
    sim = result.records["simulate"]
    sim_tau = np.zeros(len(q0))
    if sim.state in ("computed", "cached"):
        with np.load(Path(sim.path) / "artifact.npz") as z:
            sim_tau = np.abs(z["joint_torque"]).max(0)
    plan_tau = np.abs(tau).max(0)
    plan_speed = np.abs(np.diff(q, axis=0) / np.diff(t)[:, None]).max(0)
    servos = {s["name"]: s for s in cfg.stage.fabricate.servos}
    drives = [r for r in rows if r["kind"] == "drive"]
    assert len(drives) == len(q0)
    for j, r in enumerate(drives):
        need = float(r["torque_needed_Nm_x1.5"])
        assert need >= 1.5 * max(plan_tau[j], sim_tau[j]) * (1 - 1e-3), (task, j)
        assert float(r["speed_needed_rad_s_x1.5"]) >= 1.5 * plan_speed[j] * (1 - 1e-3)
        if r["item"] in servos:
            assert servos[r["item"]]["torque"] >= need * (1 - 1e-3)
    return "exported", "", {"frame_error": frame_err, "mass_ratio": mass / mass_urdf,
                            "metrics": rec.metrics}


def test_every_designed_hand_of_the_catalogue_is_exported_and_matches_its_model(
        catalogue_outputs):
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    tasks = catalogue()
    with ProcessPoolExecutor(max_workers=2,
                             mp_context=multiprocessing.get_context("spawn")) as pool:
        checked = list(pool.map(_check, [catalogue_outputs] * len(tasks), tasks))
    exported = []
    for task, (state, reason, figures) in zip(tasks, checked):
        if state == "short":  # no whole-hand plan: a shortfall its baseline records
            base = json.loads((BASELINES / f"{task}.json").read_text())
            assert base.get("states", {}).get("whole_hand") == "failed", (task, reason)
        if state != "exported":
            continue
        exported.append(task)
        assert figures["frame_error"] <= 1e-4, (task, figures["frame_error"])
        assert abs(figures["mass_ratio"] - 1.0) <= 0.10, (task, figures["mass_ratio"])
        m = figures["metrics"]
        assert m["watertight"] and m["overlap_outside_joints"] <= 1e-9, (task, m)
        assert m["mass_ratio"] == pytest.approx(figures["mass_ratio"], rel=1e-3)
    print(f"{len(exported)} designed hands exported: {exported}")
    assert len(exported) >= 20, exported
