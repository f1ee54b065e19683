"""Stage ``fabricate``: what a workshop builds the hand from.

In: the hand and the plan it executes: the refine stage's where the DAG has one
(``pipeline=refine_fabricate``: the hand refined in simulation, its re-fitted plan and
refined settings), else the whole-hand stage's; and the simulation's runs of the plan (the
nominal run and the perturbed ones) for the drives' peaks: the simulate stage's entry where it
ran this hand and has one, else the same runs made here.

Out: ``parts/<link>.stl`` (one solid per link and the palm, millimetres, each in its URDF
link's frame: print them), ``assembly/<link>.stl`` and ``hand_assembly.stl`` (the parts
placed at the plan's first frame, palm frame), ``bom.csv`` (parts, shafts and bearings,
each drive's peak torque and speed with the servo that covers it), ``fabrication.json``
(the checks) and ``assembly.png``.

The export is checked from the written files against the exported URDF (see
:mod:`stages.lib.hands.fabrication_check`); a check that fails fails the stage, its files kept
in the run for inspection.
"""
from __future__ import annotations

import json
import time
from typing import Any

import numpy as np
from omegaconf import OmegaConf

from pipeline.artifacts import load_arrays
from pipeline.errors import StageFailed
from stages.lib.geometry.stl import write_stl
from stages.lib.hands import bom
from stages.lib.hands import fabrication as fab
from stages.lib.hands.fabrication_check import check_export
from stages.lib.hands.morphology import Hand


def run(ctx: Any) -> dict[str, Any]:
    t0 = time.perf_counter()
    params = OmegaConf.to_container(ctx.cfg.stage.fabricate, resolve=True)
    plan_entry = design(ctx)
    hand = Hand.from_dict(json.loads(plan_entry.file("morphology.json").read_text()))
    plan = plan_entry.arrays()
    q_plan = np.asarray(plan["q"], float)
    build = fab.Build.from_config(params)
    try:
        parts = fab.hand_parts(hand, build, q_plan)
    except ValueError as err:
        raise StageFailed(f"the hardware does not fit: {err}", {"status": "failed"}) from err
    poses = fab.link_poses(hand, q_plan[0])
    for sub in ("parts", "assembly"):
        ctx.path(sub).mkdir()
    files, combined_v, combined_t, rows = [], [], [], []
    for p in parts:
        V, T = fab.mesh(p.solid)
        write_stl(ctx.path(f"parts/{p.name}.stl"), V, T, p.name)
        Vp, Tp = fab.mesh(fab.placed(p.solid, poses[p.link]))
        write_stl(ctx.path(f"assembly/{p.name}.stl"), Vp, Tp, p.name)
        combined_t.append(Tp + sum(len(v) for v in combined_v))
        combined_v.append(Vp)
        files.append((p.name, p.link, ctx.path(f"parts/{p.name}.stl"),
                      ctx.path(f"assembly/{p.name}.stl")))
        rows.append({"name": p.name, "file": f"parts/{p.name}.stl",
                     "volume": p.solid.volume() * 1e-9,
                     "mass": p.solid.volume() * 1e-9 * hand.density})
    write_stl(ctx.path("hand_assembly.stl"), np.vstack(combined_v), np.vstack(combined_t),
              f"{hand.name} assembled")
    # the joint hardware: per joint a shaft through both bosses and a bearing
    n_joints = sum(f.joints for f in hand.fingers)
    shaft_mass = [np.pi * (0.5 * build.shaft_diameter) ** 2 * (2 * f.link_radius
                                                                + build.clearance)
                  * float(params["shaft_density"]) for f in hand.fingers
                  for _ in range(f.joints)]
    bearing = params["bearing"]
    hardware = [{"name": f"shaft {build.shaft_diameter * 1e3:g} mm, steel",
                 "quantity": n_joints, "mass": float(sum(shaft_mass))},
                {"name": f"bearing {bearing['name']}", "quantity": n_joints,
                 "mass": n_joints * float(bearing["mass"])}]
    hardware_mass = sum(h["mass"] for h in hardware)
    reaches = fab.reaches(hand, q_plan)
    joints = [(f"{f.name}_j{i}", float(r[i])) for f, r in zip(hand.fingers, reaches)
              for i in range(f.joints)]
    angles = {f"{f.name}_j{i}": float(a) for f, s in zip(hand.fingers, hand.q_slices())
              for i, a in enumerate(f.joint_angles(q_plan[0][s]))}
    check = check_export(files, plan_entry.file("hand.urdf"), angles, joints, hand.density,
                         hardware_mass)
    # the drives: the plan's peaks, and those of the simulation's runs (nominal and perturbed)
    runs = simulated_runs(ctx, plan_entry, hand)
    simulated = [(r["torque_peak"], r["speed_peak"]) for r in runs if "torque_peak" in r]
    safety = float(params["safety_factor"])
    drive_rows = bom.drives(hand, bom.plan_peaks(plan["t"], q_plan, plan["joint_torque"]),
                            simulated, safety, params["servos"])
    bom.write_bom(ctx.path("bom.csv"), rows, hardware, drive_rows, safety)
    covered = sum(bool(d["servo"]) for d in drive_rows)
    servo_mass = sum(d["servo_mass"] for d in drive_rows if d["servo"])
    figure(ctx.path("assembly.png"), np.vstack(combined_v), np.vstack(combined_t),
           f"{ctx.cfg.task.name}: {len(parts)} parts, {check.mass * 1e3:.0f} g printed and "
           f"hardware, {covered} of {len(drive_rows)} drives covered")
    report = {"parts": [r["name"] for r in rows], "checks": {
        "not_closed": check.not_closed, "not_one_piece": check.not_one_piece,
        "frame_error_max": check.frame_error_max,
        "rotation_error_max_deg": check.rotation_error_max_deg,
        "overlapping": check.overlapping, "mass": check.mass,
        "mass_solids": check.mass_solids, "mass_urdf": check.mass_urdf},
        "reach": {n: r for n, r in joints}, "drives": drive_rows,
        "simulated_runs": len(simulated),
        "simulated_successes": int(sum(bool(r["success"]) for r in runs))}
    ctx.write_json("fabrication.json", report)
    metrics = {"parts": len(parts), "mass": check.mass, "mass_solids": check.mass_solids,
               "mass_urdf": check.mass_urdf, "mass_ratio": check.mass_ratio,
               "mass_with_servos": check.mass + servo_mass,
               "frame_error_max": check.frame_error_max,
               "rotation_error_max_deg": check.rotation_error_max_deg,
               "overlap_outside_joints": check.overlap_outside_joints,
               "watertight": not check.not_closed and not check.not_one_piece,
               "matches_model": check.ok,
               "drives": len(drive_rows), "drives_covered": covered,
               "simulated_runs": len(runs),
               "simulated_successes": int(sum(bool(r["success"]) for r in runs)),
               "refined": plan_entry.refined,
               "seconds": time.perf_counter() - t0}
    if not check.ok:
        raise StageFailed("the export does not match the hand model: "
                          + "; ".join(check.failures()), {**metrics, "status": "failed"})
    return {**metrics, "status": "ok"}


def simulated_runs(ctx: Any, plan_entry: Any, hand: Hand) -> list[dict[str, Any]]:
    """The simulation's runs of the plan (the nominal one and the first
    ``profile.simulate.perturbed`` held-out draws, the same controller), each with its
    verdict and its drives' peaks: the simulate stage's, where it has an entry; else made
    here as it makes them, so that a hand whose simulation falls short is still exported,
    its drives sized by what the runs asked of them."""
    if "simulate" in ctx.inputs and not plan_entry.refined:
        return recorded_runs(ctx.inputs["simulate"])
    from stages.lib.physics import robust
    from stages.lib.physics.evaluate import trials
    from stages.lib.physics.perturb import n_links
    from stages.lib.physics.trial import Setup

    c = ctx.cfg
    task, obj, params, rb = (OmegaConf.to_container(n, resolve=True)
                             for n in (c.task, c.object, plan_entry.settings(c.stage.simulate),
                                       c.robustness))
    setup = Setup.from_entry(task, obj, params, plan_entry)
    ps = [None] + robust.first_draws(rb, n_links(hand), int(c.profile.simulate.perturbed))
    with trials(setup, ctx.dask, small=True) as evaluate:
        ctx.log(f"{len(ps)} simulated runs for the drives' peaks {evaluate.where}")
        return evaluate([params] * len(ps), ps)


class Design:
    """The hand to build and the plan it executes, read like a whole-hand entry
    (``file``, ``arrays``, ``meta``), with the controller's settings that run it."""

    def __init__(self, plan_entry: Any, refine_entry: Any = None) -> None:
        self.whole_hand = plan_entry
        self.refine = refine_entry
        self.refined = refine_entry is not None

    def file(self, name: str) -> Any:
        return (self.refine or self.whole_hand).file(name)

    def arrays(self) -> dict[str, np.ndarray]:
        if self.refine is None:
            return self.whole_hand.arrays()
        return load_arrays(self.refine.file("plan.npz"))

    @property
    def meta(self) -> dict[str, Any]:
        # the hand's mounting and the contacts' friction: the refinement changes neither
        return self.whole_hand.meta

    def settings(self, node: Any) -> Any:
        """``stage.simulate`` with the refined settings put in (refined.yaml)."""
        if self.refine is None:
            return node
        return OmegaConf.merge(node, OmegaConf.load(self.refine.file("refined.yaml")))


def design(ctx: Any) -> Design:
    """The refine stage's hand and plan where the DAG has that stage, else the whole-hand
    stage's."""
    return Design(ctx.inputs["whole_hand"], ctx.inputs.get("refine"))


def recorded_runs(entry: Any) -> list[dict[str, Any]]:
    """A simulate entry's runs: the nominal one (its verdict, and its drives' peaks from the
    recorded torques and speeds) and the perturbed ones (``perturbed.json``)."""
    a, m = entry.arrays(), entry.metrics
    nominal = {"success": bool(m["success"]), "cause": m.get("cause", ""),
               "torque_peak": np.abs(a["joint_torque"]).max(axis=0).tolist(),
               "speed_peak": np.abs(a["qd"]).max(axis=0).tolist()}
    try:
        perturbed = json.loads(entry.file("perturbed.json").read_text())["runs"]
    except FileNotFoundError:  # a simulation without perturbed runs
        perturbed = []
    return [nominal, *perturbed]


def figure(path: Any, V: np.ndarray, T: np.ndarray, title: str) -> None:
    """The assembled hand, shaded, from two sides."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    fig = Figure(figsize=(9, 4.5), dpi=110)
    FigureCanvasAgg(fig)
    tri = V[T]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    light = np.array([0.4, -0.5, 0.75]) / np.linalg.norm([0.4, -0.5, 0.75])
    shade = 0.35 + 0.65 * np.clip(n @ light, 0.0, 1.0)
    colour = np.column_stack([0.55 * shade, 0.65 * shade, 0.85 * shade, np.ones(len(shade))])
    lo, hi = V.min(0), V.max(0)
    half = 0.5 * float((hi - lo).max())
    mid = 0.5 * (lo + hi)
    for k, (elev, azim) in enumerate(((25, -60), (-20, 30))):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        ax.add_collection3d(Poly3DCollection(tri, facecolors=colour, edgecolors="none"))
        for i, lim in enumerate((ax.set_xlim, ax.set_ylim, ax.set_zlim)):
            lim(mid[i] - half, mid[i] + half)
        ax.set_box_aspect((1, 1, 1))
        ax.view_init(elev=elev, azim=azim)
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("y (mm)")
        ax.set_zlabel("z (mm)")
    fig.suptitle(title, fontsize=10)
    fig.savefig(path)
