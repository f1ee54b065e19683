"""One simulated execution of a whole-hand plan: the scene, the controller and the verdict,
shared by the ``simulate`` stage (the nominal run, with its record and figures) and by the
robustness and refinement stages (many runs, each under a perturbation, the verdict only).

The controller is designed on the nominal model: it is set up on the nominal scene (the
plan's hand, object mass and friction, start pose) and then drives the perturbed one, so a
heavier object or a slipperier surface is news to it, as on a bench. At run time it reads
the perturbed scene's joint and object states, which is what its sensors would measure.
"""
from __future__ import annotations

import copy
import hashlib
import json
import pickle
from collections import OrderedDict
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Mapping

import numpy as np

from pipeline.errors import StageFailed
from stages.lib.geometry import so3
from stages.lib.hands.morphology import Hand
from stages.lib.physics import step
from stages.lib.physics.controllers import Track
from stages.lib.physics.impedance import ObjectImpedance
from stages.lib.physics.loop import cause, outcome, simulate
from stages.lib.physics.object_feedback import ObjectFeedback
from stages.lib.physics.perturb import Perturbation, perturbed_hand
from stages.lib.physics.scene import Scene, SceneSettings, build_scene
from stages.lib.physics.squeeze import squeeze_torques
from stages.lib.tasks.model import ObjectModel, gravity_vector

@dataclass
class Setup:
    """Everything a run needs, as plain data (it travels to Dask workers)."""

    task: dict
    obj: dict  # the object's config node
    params: dict  # stage.simulate
    plan: dict  # the whole-hand entry's arrays
    hand: dict  # Hand.to_dict()
    base_pos: np.ndarray
    base_quat: np.ndarray
    contact_mu: list  # per plan contact

    @classmethod
    def from_entry(cls, task: Mapping[str, Any], obj: Mapping[str, Any],
                   params: Mapping[str, Any], entry: Any) -> "Setup":
        """From a whole-hand cache entry."""
        arrays = entry.arrays()
        meta = entry.meta
        hand = json.loads(entry.file("morphology.json").read_text())
        return cls(dict(task), dict(obj), dict(params), dict(arrays),
                   hand, np.asarray(meta["base_pos"], float),
                   np.asarray(meta["base_quat"], float), list(meta["contact_mu"]))

    def digest(self) -> str:
        """What the controller set up on the nominal model depends on, as one hash."""
        return hashlib.sha256(pickle.dumps(
            (self.task, self.obj, self.params, self.hand, self.contact_mu,
             self.base_pos.tobytes(), self.base_quat.tobytes(),
             sorted((k, np.asarray(v).tobytes()) for k, v in self.plan.items())))).hexdigest()

    def with_params(self, params: Mapping[str, Any]) -> "Setup":
        return Setup(self.task, self.obj, dict(params), self.plan, self.hand, self.base_pos,
                     self.base_quat, self.contact_mu)


@lru_cache(maxsize=8)
def _object(obj_json: str) -> ObjectModel:
    # a mesh object loads once per process, not once per run
    return ObjectModel.from_config(json.loads(obj_json))


def object_model(obj: Mapping[str, Any]) -> ObjectModel:
    return _object(json.dumps(obj, sort_keys=True))


def scene_for(setup: Setup, p: Perturbation | None = None) -> tuple[Any, Scene]:
    """The scene (MjSpec and compiled) under a perturbation (None: the nominal one), with the
    hand at the plan's first joint positions."""
    import mujoco

    p = p or Perturbation()
    hand = perturbed_hand(Hand.from_dict(setup.hand), p)
    obj = object_model(setup.obj)
    task, plan = setup.task, setup.plan
    q0 = plan["object_quat"][0]
    pos0 = plan["object_pos"][0] + np.asarray(p.offset_pos, float)
    quat0 = so3.mul(so3.exp(np.asarray(p.offset_rot, float)), q0)
    table = task.get("table")
    if table is not None and p.friction_scale != 1.0:
        table = {**table, "mu": float(table["mu"]) * p.friction_scale}
    spec = build_scene(hand, setup.base_pos, setup.base_quat, obj.shape,
                       obj.mass * p.mass_scale, obj.inertia * p.mass_scale,
                       float(task["mu"]) * p.friction_scale, gravity_vector(task), table, pos0,
                       quat0, SceneSettings.from_config(setup.params["scene"]),
                       name=str(task["name"]))
    scene = Scene.compile(spec, hand)
    scene.set_hand(plan["q"][0])
    mujoco.mj_forward(scene.model, scene.data)
    return spec, scene


def controller(scene: Scene, plan: Mapping[str, np.ndarray], params: Mapping[str, Any],
               mu: float, mu_of_contacts: list[float]) -> Track | ObjectImpedance:
    """The controller ``stage.simulate.controller`` names, set up from the plan on the
    (nominal) scene."""
    if params["controller"] == "object_impedance":
        try:
            return ObjectImpedance.from_plan(scene, plan, params["object_impedance"], mu,
                                             params["track"])
        except ValueError as err:
            raise StageFailed(str(err), {"status": "failed"}) from err
    tau = np.asarray(plan["joint_torque"], float)
    sq = params["track"].get("squeeze")
    bad = None
    if sq:
        extra, bad = squeeze_torques(scene, plan, np.asarray(mu_of_contacts, float),
                                     float(sq["friction_margin"]), float(sq["normal_min"]))
        tau = tau + extra
    ctl = Track.from_plan(scene, plan["t"], plan["q"], tau, params["track"])
    ctl.squeeze_infeasible = bad
    fb = params["track"].get("object_feedback")
    if fb:
        ctl.feedback = ObjectFeedback.from_plan(plan, scene, fb, mu)
    return ctl


#: controllers set up on the nominal model, per setup digest, in this process: every
#: perturbed run of a batch starts from a copy of the same one (its squeeze programme, one
#: cone programme per plan frame, solved once)
_NOMINAL: "OrderedDict[str, Track | ObjectImpedance]" = OrderedDict()
NOMINAL_KEPT = 4


def nominal_controller(setup: Setup, nominal_scene: Scene | None = None
                       ) -> Track | ObjectImpedance:
    """A fresh controller (its state at rest) set up on the nominal scene of ``setup``."""
    key = setup.digest()
    if key not in _NOMINAL:
        scene = nominal_scene if nominal_scene is not None else scene_for(setup)[1]
        _NOMINAL[key] = controller(scene, setup.plan, setup.params, float(setup.task["mu"]),
                                   setup.contact_mu)
        while len(_NOMINAL) > NOMINAL_KEPT:
            _NOMINAL.popitem(last=False)
    _NOMINAL.move_to_end(key)
    return copy.deepcopy(_NOMINAL[key])


class NoisyDrives:
    """A controller's torques plus white noise of ``std`` (nq,) N m at every step."""

    def __init__(self, inner: Any, std: np.ndarray, seed: int) -> None:
        self.inner, self.std = inner, np.asarray(std, float)
        self.rng = np.random.default_rng(seed)

    def __call__(self, t: float, scene: Scene) -> np.ndarray:
        return self.inner(t, scene) + self.std * self.rng.standard_normal(self.std.shape)

    @property
    def last(self) -> dict[str, np.ndarray]:
        return getattr(self.inner, "last", {})


def hand_active(plan: Mapping[str, np.ndarray]) -> np.ndarray:
    """(T,) the frames where the plan has a finger on the object."""
    return ((np.asarray(plan["contact_c"]) > 0.5)
            & ~np.asarray(plan["contact_is_environment"], bool)[None]).any(1)


def judge(ctl: Track | ObjectImpedance, sim: dict[str, np.ndarray],
          plan: Mapping[str, np.ndarray], tau_max: np.ndarray) -> dict[str, Any]:
    """The run's outcome against the plan (DESIGN 11's success), or against its commanded
    step when the controller has one."""
    active = hand_active(plan)
    if isinstance(ctl, ObjectImpedance) and ctl.step is not None:
        return stepped_outcome(ctl, sim, plan, tau_max, active)
    return outcome(sim, plan["t"], plan["object_pos"], plan["object_quat"], tau_max, active)


def stepped_outcome(ctl: ObjectImpedance, sim: dict[str, np.ndarray],
                    plan: Mapping[str, np.ndarray], tau_max: np.ndarray,
                    hand_active: np.ndarray) -> dict[str, Any]:
    """A run with a commanded step is judged by the step (Wimböck et al.'s experiments):
    success is the virtual frame settled within the band of the commanded value at the end,
    with the object not dropped. The object's errors are measured against its pose carried
    rigidly with the commanded frame. Fingertips that roll turn the object further than the
    frame; that is reported beside the step, not judged."""
    t = sim["t"]
    ref_p, ref_q = ctl.object_reference(t, plan["t"], plan["object_pos"], plan["object_quat"])
    res = outcome(sim, t, ref_p, ref_q, tau_max,
                  np.interp(t, plan["t"], hand_active.astype(float)) > 0.5)
    resp = step.report(sim, ctl.step, ctl.xi, np.concatenate([ctl.K_t, ctl.K_r]))
    ok = not res["stopped"] and not res["dropped"] and resp["final_error"] <= step.BAND
    res.update({f"step_{k}": v for k, v in resp.items()}, success=bool(ok))
    res["cause"] = "" if ok else (cause(res) if res["dropped"] or res["stopped"] else
                                  f"the step settles {resp['final_error'] * 100:.1f} % off")
    return res


def execute(setup: Setup, p: Perturbation | None = None, record_every: int = 10
            ) -> tuple[dict[str, Any], dict[str, np.ndarray], Any, Scene, Any]:
    """Run the plan under a perturbation: (outcome, record, spec, scene, controller). The
    record's times are the plan's."""
    params, plan = setup.params, setup.plan
    spec, scene = scene_for(setup, p)
    ctl = nominal_controller(setup, scene if p is None else None)
    drive = (NoisyDrives(ctl, p.torque_noise * scene.hand.tau_max, p.noise_seed)
             if p is not None and p.torque_noise > 0 else ctl)
    t_plan = plan["t"]
    sim = simulate(scene, drive, float(t_plan[-1] - t_plan[0]), int(record_every),
                   settle=float(params["settle"]))
    sim["t"] = sim["t"] + float(t_plan[0])
    return judge(ctl, sim, plan, scene.hand.tau_max), sim, spec, scene, ctl


#: the figures of a run that the robustness and refinement stages keep
OUTCOME_KEYS = ("success", "position_error_max", "position_error_final",
                "orientation_error_max_deg", "orientation_error_final_deg", "dropped",
                "torque_saturated_fraction", "hand_penetration_max", "blow_up")


def run_trial(setup: Setup, p: Perturbation | None = None, record_every: int = 10
              ) -> dict[str, Any]:
    """One run's verdict (OUTCOME_KEYS and ``cause``) and the drives' peak torque and speed
    per coordinate; a controller that cannot be set up for the plan is a failed run with
    that cause."""
    try:
        res, sim = execute(setup, p, record_every)[:2]
    except StageFailed as err:
        return {**{k: (False if k in ("success", "dropped", "blow_up") else float("nan"))
                   for k in OUTCOME_KEYS}, "cause": str(err)}
    out = {k: res[k] for k in OUTCOME_KEYS}
    out["cause"] = res["cause"]
    # what the drives gave, per hand coordinate, on the record (a servo's sizing)
    out["torque_peak"] = np.abs(sim["tau"]).max(axis=0).tolist()
    out["speed_peak"] = np.abs(sim["qd"]).max(axis=0).tolist()
    return out
