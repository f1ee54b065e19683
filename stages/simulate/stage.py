"""Stage ``simulate``: the whole-hand plan executed in MuJoCo, as a check by physics the plan
was not optimised against (DESIGN 11).

The scene (stages.lib.physics.scene) holds the hand from the whole-hand entry, the object as a free
body and the table; the hand starts at the plan's first joint positions and the object at
its first pose, at rest. The controller (``stage.simulate.controller``) drives the hand's
actuators over the plan's duration; the run is then judged against the planned object path:
success is a final error within 5 mm and 5 deg, a largest error within 15 mm and 15 deg, and
no drop. A run that misses fails the stage with its cause (dropped, torque saturation, finger
collision, slip).

Beside the nominal run, the first ``profile.simulate.perturbed`` draws of the held-out
perturbation set (the ``robustness`` group, the robustness stage's draws) are run with the
same controller, set up on the nominal model and not told: their success rate, error
percentiles, failure causes and the worst draw's cause are reported (``success_rate``,
``perturbed_*``), not judged. They run on the process's Dask client when it has one, else
on processes forked from the stage's (stages.lib.physics.evaluate).

The nominal run is rendered by MuJoCo from the scene it ran in: ``render.png`` and the
animated ``run.webp`` (stages.lib.physics.render), which the run report shows first.
"""
from __future__ import annotations

import time
from typing import Any

import numpy as np

from pipeline.errors import StageFailed
from stages.lib.geometry import so3
from stages.lib.hands.kinematics import finger_fk
from stages.lib.hands.morphology import Hand
from stages.lib.physics import render, robust
from stages.lib.physics.controllers import Track
from stages.lib.physics.evaluate import trials
from stages.lib.physics.impedance import ObjectImpedance
from stages.lib.physics.perturb import n_links
from stages.lib.physics.trial import Setup, execute, object_model
from stages.lib.viz.hand_scene import write_scene
from stages.nodes import stage_nodes
from stages.params import SimulateBudget
from stages.simulate import plots



def coordinate_names(hand: Hand) -> list[str]:
    return [f"{f.name}_q{d}" for f in hand.fingers for d in range(f.dof)]


def run(ctx: Any) -> dict[str, Any]:
    import mujoco

    t0 = time.perf_counter()
    task, obj_cfg, params, budget = stage_nodes(ctx, "simulate")
    setup = Setup.from_entry(task, obj_cfg, params, ctx.inputs["whole_hand"])
    plan = setup.plan
    hand = Hand.from_dict(setup.hand)
    obj = object_model(obj_cfg)
    base_p, base_q = setup.base_pos, setup.base_quat
    t_trial = time.perf_counter()
    res, sim, spec, scene, ctl = execute(setup, None, int(budget["record_every"]))
    t_trial = time.perf_counter() - t_trial
    # at rest (every coordinate at 0, within its range) no two parts of the hand touch
    scene.set_hand(np.clip(np.zeros(hand.nq), hand.q_min, hand.q_max))
    mujoco.mj_forward(scene.model, scene.data)
    rest_contacts = len(scene.hand_contacts())
    ctx.path("scene.xml").write_text(spec.to_xml())
    t_plan = plan["t"]
    ctx.save_arrays(t=sim["t"], q=sim["q"], qd=sim["qd"], joint_torque=sim["tau"],
                    object_pos=sim["object_pos"], object_quat=sim["object_quat"],
                    finger_force=sim["finger_force"],
                    hand_penetration=sim["hand_penetration"],
                    **{k: v for k, v in sim.items() if k.startswith("controller_")})
    ctx.meta.update(controller=params["controller"], hand=hand.name,
                    coordinates=coordinate_names(hand), timestep=scene.model.opt.timestep,
                    **controller_meta(ctl))
    title = f"{task['name']} ({hand.name} hand, {params['controller']})"
    plots.tracking(ctx.path("tracking.png"), t_plan, plan["object_pos"], plan["object_quat"],
                   sim["t"], sim["object_pos"], sim["object_quat"], title)
    if isinstance(ctl, ObjectImpedance):
        plots.impedance(ctx.path("impedance.png"), sim, title)
    # the replay at the plan's frame rate: the hand's simulated joints and contact forces
    every = max(1, int(round(float(np.median(np.diff(t_plan))) / (sim["t"][1] - sim["t"][0]))))
    k = np.arange(0, len(sim["t"]), every)
    tips = np.stack(_tip_points(hand, base_p, base_q, sim["q"][k]), axis=1)
    fmax = float(np.abs(sim["finger_force"]).max(initial=0.0))
    write_scene(ctx.path("scene.mcap"), hand, sim["q"][k], sim["t"][k], obj.shape,
                sim["object_pos"][k], sim["object_quat"][k], tips, sim["finger_force"][k],
                np.ones(tips.shape[:2]), base_p, base_q,
                0.5 * obj.shape.bounding_radius() / max(fmax, 1e-9),
                qd=sim["qd"][k], tau=sim["tau"][k])
    # a profile of one's own may leave it out: the schema's default then
    frames = budget.get("animation_frames", SimulateBudget.animation_frames)
    rendered = pictures(ctx, scene, hand, base_p, obj, sim, int(frames))
    metrics: dict[str, Any] = {"controller": params["controller"], **res, **rendered,
                               **controller_metrics(ctl, sim),
                               "rest_hand_contacts": rest_contacts,
                               "simulated_seconds": float(sim["t"][-1] - sim["t"][0]),
                               "trial_seconds": t_trial,
                               "seconds": time.perf_counter() - t0}
    # the trial's: simulated time (the settle included) over its wall time
    metrics["real_time_factor"] = ((metrics["simulated_seconds"] + float(params["settle"]))
                                   / max(t_trial, 1e-9))
    metrics.update(perturbed(ctx, setup, hand, int(budget["perturbed"])))
    if not res["success"]:
        metrics["status"] = "failed"
        raise StageFailed(f"simulated run falls short: {res['cause']}", metrics)
    metrics["status"] = "ok"
    return metrics


def pictures(ctx: Any, scene: Any, hand: Hand, base_p: np.ndarray, obj: Any,
             sim: dict[str, np.ndarray], count: int) -> dict[str, Any]:
    """The run rendered by MuJoCo: ``render.png``, the hand holding the object halfway
    through, and ``run.webp``, ``count`` frames of the run in real time; where no renderer
    can be had, a line in the log and none (the run is judged all the same)."""
    idx = render.sample(sim["t"], count)
    reach = max(float(np.sum(f.lengths)) + float(f.tip_radius) for f in hand.fingers)
    lookat, distance = render.view(sim["object_pos"], base_p, obj.shape.bounding_radius(),
                                   reach)
    try:
        images = render.frames(scene, sim["q"][idx], sim["object_pos"][idx],
                               sim["object_quat"][idx], lookat, distance)
    except render.RenderUnavailable as exc:
        ctx.log(f"the run is not rendered: {exc}")
        return {"rendered": False}
    render.write_still(ctx.path("render.png"), images[len(images) // 2])
    render.write_animation(ctx.path("run.webp"), images, float(sim["t"][-1] - sim["t"][0]))
    return {"rendered": True, "animation_frames": len(images)}


def perturbed(ctx: Any, setup: Setup, hand: Hand, n: int) -> dict[str, Any]:
    """The first n draws of the held-out perturbation set run as the nominal one was: the
    success rate, the figures of robust.summary (prefixed ``perturbed_``) and the cause of
    the worst draw (the largest error over the bar; a failed one before a successful one)."""
    if n == 0:
        return {}
    from omegaconf import OmegaConf

    cfg = OmegaConf.to_container(ctx.cfg.robustness, resolve=True)
    ps = robust.first_draws(cfg, n_links(hand), n)
    t0 = time.perf_counter()
    with trials(setup, ctx.dask, small=True) as evaluate:
        ctx.log(f"{n} perturbed runs {evaluate.where}")
        outs = evaluate([setup.params] * n, ps)
    worst = max(outs, key=lambda o: (not o["success"], robust.run_error(o, cap=False)))
    figures = robust.summary(outs, prefix="perturbed_")
    out = {"success_rate": figures.pop("perturbed_success_rate"), **figures,
           "perturbed_worst_cause": worst["cause"] if not worst["success"] else "",
           "perturbed_seconds": time.perf_counter() - t0}
    ctx.write_json("perturbed.json", robust.runs_record(outs, ps))
    return out


def controller_meta(ctl: Track | ObjectImpedance) -> dict[str, Any]:
    """The controller's gains, for meta.json."""
    if isinstance(ctl, ObjectImpedance):
        return {"fingers": ctl.fingers.tolist(), "K_t": ctl.K_t.tolist(),
                "K_r": ctl.K_r.tolist(), "K_conn": ctl.K_c.tolist(), "xi": ctl.xi,
                "preload": ctl.preload.tolist()}
    return {"kp": ctl.kp.tolist(), "kd": ctl.kd.tolist()}


def controller_metrics(ctl: Track | ObjectImpedance, sim: dict[str, np.ndarray]
                       ) -> dict[str, Any]:
    if not isinstance(ctl, ObjectImpedance):
        return ({} if ctl.squeeze_infeasible is None
                else {"squeeze_infeasible_frames": int(ctl.squeeze_infeasible)})
    return {"preload_max": float(ctl.preload.max(initial=0.0)),
            "preload_infeasible_frames": int(ctl.preload_infeasible)}


def _tip_points(hand: Hand, base_p: np.ndarray, base_q: np.ndarray, q: np.ndarray
                ) -> list[np.ndarray]:
    """Each finger's tip centre (world, (K, 3)) at the joint coordinates q (K, nq)."""
    R = so3.to_matrix(base_q)
    return [base_p + finger_fk(f, q[:, s]).tip @ R.T
            for f, s in zip(hand.fingers, hand.q_slices())]
