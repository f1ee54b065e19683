"""Stage ``grasp_quality``: how good the grasp is along the motion, which forces the fingers
should apply and which torques the joints need (003's grasp-quality measures, 002's grasp-force
optimisation).

It runs on the whole-hand plan (the default DAG: the hand's Jacobians give joint torques and
their limits enter the force optimisation), or on a floating plan alone
(``pipeline=floating_grasp``: wrench-space measures and forces, no torques). Every
``stride``-th frame is analysed, and the last.
"""
from __future__ import annotations

import json
import time
from typing import Any

import numpy as np
from omegaconf import OmegaConf

from pipeline.errors import StageFailed
from stages.lib.geometry import so3
from stages.grasp_quality.analysis import (LINEARISATION_EDGES, FrameAnalysis, HandFrames,
                                           required_wrenches)
from stages.grasp_quality.plots import quality_over_time
from stages.lib.hands.morphology import Hand
from stages.lib.tasks.model import ObjectModel


def _hand(entry: Any, arrays: dict[str, np.ndarray]) -> HandFrames | None:
    if "q" not in arrays:
        return None
    d = json.loads(entry.file("morphology.json").read_text())
    return HandFrames(Hand.from_dict(d), so3.to_matrix(np.asarray(d["base_quat"], float)),
                      arrays["q"], arrays["fingertip_offset_local"],
                      arrays["finger_of_contact"].astype(np.int64))


def _finite_min(x: np.ndarray) -> float:
    """The smallest value over the frames where a measure was computed (0 if none)."""
    x = x[np.isfinite(x)]
    return float(x.min()) if len(x) else 0.0


def run(ctx: Any) -> dict[str, Any]:
    t0 = time.perf_counter()
    params = OmegaConf.to_container(ctx.cfg.stage.grasp_quality, resolve=True)
    budget = OmegaConf.to_container(ctx.cfg.profile.grasp_quality, resolve=True)
    source = "whole_hand" if "whole_hand" in ctx.inputs else "floating"
    entry = ctx.inputs[source]
    a = entry.arrays()
    meta = entry.meta
    shape = ObjectModel.from_config(OmegaConf.to_container(ctx.cfg.object, resolve=True)).shape
    hand = _hand(entry, a)
    T, N = a["contact_c"].shape
    mu = np.asarray(meta.get("contact_mu") or [meta["mu"]] * N, dtype=float)
    env = np.asarray(a["contact_is_environment"], dtype=bool)
    stride = max(1, int(budget["stride"]))
    frames = np.unique(np.append(np.arange(0, T, stride), T - 1))
    wrench = required_wrenches(a["t"], a["object_pos"], a["object_quat"], float(meta["mass"]),
                               np.asarray(meta["inertia"]), np.asarray(meta["gravity"]))
    fscale = max(float(np.abs(wrench[:, :3]).max()), float(meta["mass"]) * 9.81, 1e-3)
    an = FrameAnalysis(N, mu, shape.bounding_radius(), params, hand, fscale)
    hnd = hand.hand if hand is not None else None
    nq = hnd.nq if hnd is not None else 0
    F = len(frames)
    out = {k: np.zeros(F) for k in ("epsilon_l1", "epsilon_linf", "volume_l1", "volume_linf",
                                    "epsilon_exact", "epsilon_exact_gap", "force_margin")}
    closure = np.zeros(F, dtype=bool)
    lin_err = np.full((F, len(LINEARISATION_EDGES)), np.nan)
    f_opt = np.zeros((F, N, 3))
    residual = np.zeros((F, 6))
    tau_opt = np.zeros((F, nq))
    tau_plan = np.zeros((F, nq))
    statuses = []
    t_frame = []
    exact_every = max(1, int(budget["exact_every"]))
    for n, t in enumerate(frames):
        ts = time.perf_counter()
        active = a["contact_c"][t] > 0.5
        pts = a["contact_pos_world"][t]
        # a contact's cone axis: into the object for a finger, the table's +z for the table
        # (the object's normal at a box corner is up to 90 degrees from it)
        nin = np.where(env[:, None], np.array([0.0, 0.0, 1.0]), -a["contact_normal_world"][t])
        centre = a["object_pos"][t]
        qd = an.quality(pts, nin, centre, active, exact=(n % exact_every == 0 or n == F - 1))
        for k in out:
            if k in qd:
                out[k][n] = qd[k]
        closure[n] = qd["force_closure"]
        lin_err[n] = qd["linearisation_error"]
        sol, A = an.optimal(int(t), pts, nin, centre, active, wrench[t],
                            -hnd.tau_max if hnd is not None else None,
                            hnd.tau_max if hnd is not None else None)
        out["force_margin"][n] = sol.margin
        statuses.append(sol.status)
        f_opt[n] = sol.forces
        residual[n] = sol.residual
        if A is not None:
            tau_opt[n] = A @ sol.forces.ravel()
            tau_plan[n] = A @ (a["contact_force_world"][t] * a["contact_c"][t, :, None]).ravel()
        t_frame.append(time.perf_counter() - ts)
    ctx.save_arrays(frame_index=frames, t=a["t"][frames], force_closure=closure,
                    optimal_force_world=f_opt, joint_torque=tau_opt,
                    joint_torque_planned=tau_plan, linearisation_error=lin_err,
                    balance_residual=residual,
                    linearisation_edges=np.asarray(LINEARISATION_EDGES), **out)
    ctx.meta.update(source=source, edges=int(params["edges"]), cone=str(params["cone"]),
                    torque_length=shape.bounding_radius(), force_statuses=statuses)
    ratio_opt = (np.abs(tau_opt) / hnd.tau_max).max(initial=0.0) if hnd is not None else 0.0
    ratio_plan = (np.abs(tau_plan) / hnd.tau_max).max(initial=0.0) if hnd is not None else 0.0
    quality_over_time(ctx.path("grasp_quality.png"), a["t"][frames], out, tau_opt, tau_plan,
                      hnd.tau_max if hnd is not None else None,
                      f"{ctx.cfg.task.name} ({source})")
    metrics: dict[str, Any] = {
        "source": source, "frames_analysed": F, "edges": int(params["edges"]),
        "epsilon_min": float(out["epsilon_l1"].min()),
        "epsilon_linf_min": _finite_min(out["epsilon_linf"]),
        "epsilon_exact_min": _finite_min(out["epsilon_exact"]),
        "frames_without_force_closure": int((~closure).sum()),
        "worst_margin": float(out["force_margin"].min()),
        "balance_residual_force_max": float(np.linalg.norm(residual[:, :3], axis=1).max()),
        "balance_residual_torque_max": float(np.linalg.norm(residual[:, 3:], axis=1).max()),
        "frames_without_admissible_forces": int((out["force_margin"] < 0).sum()),
        "peak_torque_ratio": float(ratio_opt), "peak_torque_ratio_planned": float(ratio_plan),
        "seconds_per_frame_median": float(np.median(t_frame)),
        "seconds": time.perf_counter() - t0,
    }
    for m, col in zip(LINEARISATION_EDGES, lin_err.T):
        ok = np.isfinite(col)
        metrics[f"linearisation_error_m{m}"] = float(np.median(col[ok])) if ok.any() else 0.0
    if hnd is not None:
        peak = np.abs(tau_opt).max(axis=0, initial=0.0)
        for j, v in enumerate(peak):
            metrics[f"peak_torque_joint{j}"] = float(v)
    failed = [s for s in statuses if s not in ("optimal", "optimal_inaccurate")]
    metrics["status"] = "ok" if not failed else "solver_failed"
    metrics["converged"] = not failed
    if failed:
        raise StageFailed(f"the grasp-force programme failed on {len(failed)} of {F} frames "
                          f"({sorted(set(failed))})", metrics)
    return metrics
