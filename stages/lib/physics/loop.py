"""The closed loop: a controller drives the hand's actuators at every simulation step (the
torques clipped to the drives' limits); the state is recorded every ``record_every`` steps.
Then the outcome against the plan: the object's position and orientation error (max over the
run and at its end), whether it was dropped, how often the drives saturated, and success as
DESIGN 11 defines it."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable

import numpy as np

from stages.lib.geometry import so3

if TYPE_CHECKING:  # the scene's module loads MuJoCo's model tools: not for a reader of bars
    from stages.lib.physics.scene import Scene

#: success (DESIGN 11): the final error within these, the largest within the next, no drop
FINAL_POS_TOL, FINAL_ROT_TOL_DEG = 5e-3, 5.0
MAX_POS_TOL, MAX_ROT_TOL_DEG = 15e-3, 15.0
#: dropped: no finger touches the object for longer than this, or it is this far below plan
DROP_TIME, DROP_DEPTH = 0.1, 20e-3
#: a finger touches the object while it presses on it with more than this (N)
CONTACT_FORCE_MIN = 1e-3
#: a drive counts as saturated at this fraction of its torque limit
SATURATION = 0.999
#: a blow-up stops the run: the object faster than this (m/s; the catalogue's plans move it
#: at under 0.2 m/s, Wimböck et al.'s 60 mm impedance step at up to 2 m/s), or any joint or
#: the object turning faster than this (rad/s), or MuJoCo meeting an unstable acceleration
SPEED_MAX, SPIN_MAX = 5.0, 50.0
#: a fall stops the run too: no finger on the object for DROP_TIME (a drop by definition)
#: and the object moving faster than this (m/s), not resting on a table
FALL_SPEED = 0.5
#: every speed component under this keeps the object's speed under SPEED_MAX (a norm of
#: three components) and every spin under SPIN_MAX
QUICK_BOUND = min(SPEED_MAX / np.sqrt(3.0), SPIN_MAX)


@dataclass
class Record:
    t: list = field(default_factory=list)
    q: list = field(default_factory=list)
    qd: list = field(default_factory=list)
    tau: list = field(default_factory=list)
    object_pos: list = field(default_factory=list)
    object_quat: list = field(default_factory=list)
    finger_force: list = field(default_factory=list)
    hand_penetration: list = field(default_factory=list)
    #: what the controller reports of itself (its ``last`` mapping), per record
    controller: dict = field(default_factory=dict)

    def arrays(self) -> dict[str, np.ndarray]:
        out = {k: np.asarray(v, dtype=float) for k, v in self.__dict__.items()
               if k != "controller"}
        out.update({f"controller_{k}": np.asarray(v, dtype=float)
                    for k, v in self.controller.items()})
        return out


def simulate(scene: Scene, controller: Callable[[float, Scene], np.ndarray], duration: float,
             record_every: int = 5, settle: float = 0.0) -> dict[str, np.ndarray]:
    """Run the loop from the scene's current state for ``duration`` seconds. For ``settle``
    seconds before, the object is held where it is (the scene's weld) while the controller
    closes the grasp at the plan's start (time 0); then it is released and the plan runs.
    Recorded times count from the release; what the controller reports of itself (its
    ``last`` mapping, if it has one) is recorded as ``controller_<key>``."""
    import mujoco

    m, d = scene.model, scene.data
    tau_max = scene.hand.tau_max
    scene.hold_object(True)
    mujoco.mj_forward(m, d)
    for _ in range(int(round(settle / m.opt.timestep))):
        d.ctrl[scene.actuators] = np.clip(controller(0.0, scene), -tau_max, tau_max)
        mujoco.mj_step(m, d)
    scene.hold_object(False)
    t_release = float(d.time)
    steps = int(round(duration / m.opt.timestep))
    rec = Record()
    mujoco.mj_forward(m, d)
    lin = slice(scene.object_dof, scene.object_dof + 3)
    spin = np.ones(m.nv, dtype=bool)
    spin[lin] = False
    bad_qacc = int(mujoco.mjtWarning.mjWARN_BADQACC)
    warned = int(d.warning[bad_qacc].number)
    stop: tuple[float, str] | None = None
    untouched: float | None = None  # since when no finger has pressed on the object
    for k in range(steps + 1):
        tau = np.clip(controller(float(d.time) - t_release, scene), -tau_max, tau_max)
        if stop is None and k > 0:
            what = blow_up(d.qvel, lin, spin, int(d.warning[bad_qacc].number) > warned)
            if what is not None:
                stop = (float(d.time) - t_release, what)
        if k % record_every == 0 or k == steps or stop is not None:
            q, qd = scene.hand_q()
            p, quat = scene.object_pose()
            rec.t.append(float(d.time) - t_release)
            rec.q.append(q)
            rec.qd.append(qd)
            rec.tau.append(tau)
            rec.object_pos.append(p)
            rec.object_quat.append(quat)
            rec.finger_force.append(scene.finger_forces())
            rec.hand_penetration.append(scene.hand_penetration())
            for key, v in getattr(controller, "last", {}).items():
                rec.controller.setdefault(key, []).append(np.array(v, dtype=float))
            if touching(rec.finger_force[-1]):
                untouched = None
            elif untouched is None:
                untouched = rec.t[-1]
            v = float(np.linalg.norm(d.qvel[lin]))
            if (stop is None and untouched is not None
                    and rec.t[-1] - untouched >= DROP_TIME and v > FALL_SPEED):
                stop = (rec.t[-1], f"falling at {v:.2f} m/s, no finger on it for "
                                   f"{rec.t[-1] - untouched:.2f} s")
        if k == steps or stop is not None:
            break
        d.ctrl[scene.actuators] = tau
        mujoco.mj_step(m, d)
    out = rec.arrays()
    if stop is not None:
        out["stop_time"], out["stop_reason"] = np.array(stop[0]), np.array(stop[1])
    return out


def step_grid(t_end: float, dt: float) -> np.ndarray:
    """The simulation's step times from 0 to past t_end, on which a controller samples its
    plan once."""
    return dt * np.arange(int(np.ceil(t_end / dt)) + 2)


def step_index(t: float, dt: float, n: int) -> int | None:
    """The index of t on a step grid of n times (step_grid), or None off it."""
    k = int(round(t / dt))
    return k if 0 <= k < n and abs(t - k * dt) < 1e-9 else None


def touching(finger_force: np.ndarray) -> bool:
    """Whether a finger presses on the object (the recorded forces, n_fingers x 3)."""
    return bool((np.linalg.norm(finger_force, axis=1) > CONTACT_FORCE_MIN).any())


def blow_up(qvel: np.ndarray, lin: slice, spin: np.ndarray, unstable: bool) -> str | None:
    """What puts the state beyond the bounds of a physical run, or None."""
    if not unstable and np.abs(qvel).max(initial=0.0) < QUICK_BOUND:
        return None  # the common case, in one reduction: no bound can be crossed
    if unstable or not np.all(np.isfinite(qvel)):
        return "MuJoCo met an unstable acceleration"
    v = float(np.linalg.norm(qvel[lin]))
    if v > SPEED_MAX:
        return f"object at {v:.2f} m/s (beyond {SPEED_MAX:g} m/s)"
    w = float(np.abs(qvel[spin]).max(initial=0.0))
    if w > SPIN_MAX:
        return f"a joint or the object turning at {w:.0f} rad/s (beyond {SPIN_MAX:g} rad/s)"
    return None


def outcome(sim: dict[str, np.ndarray], plan_t: np.ndarray, plan_pos: np.ndarray,
            plan_quat: np.ndarray, tau_max: np.ndarray, hand_active: np.ndarray | None = None,
            contact_force_min: float = CONTACT_FORCE_MIN) -> dict[str, Any]:
    """The run against the plan (object positions (T, 3) and orientations (T, 4) at plan_t,
    linear and slerped in between). ``hand_active`` (T,): the frames where the plan has a
    finger on the object; only there does a run without finger contact count towards a
    drop (the object may rest on the table otherwise)."""
    t = sim["t"]
    k = np.clip(np.searchsorted(plan_t, t, side="right") - 1, 0, len(plan_t) - 2)
    s = np.clip((t - plan_t[k]) / (plan_t[k + 1] - plan_t[k]), 0.0, 1.0)
    ref_p = (1 - s)[:, None] * plan_pos[k] + s[:, None] * plan_pos[k + 1]
    ref_q = so3.slerp(plan_quat[k], plan_quat[k + 1], s)
    pos_err = np.linalg.norm(sim["object_pos"] - ref_p, axis=1)
    rel = so3.mul(sim["object_quat"], so3.conj(ref_q))
    rot_err = np.degrees(np.linalg.norm(so3.log(rel), axis=1))
    touching = np.linalg.norm(sim["finger_force"], axis=2).max(axis=1) > contact_force_min
    if hand_active is not None:
        touching |= ~np.asarray(hand_active, bool)[np.clip(
            np.searchsorted(plan_t, t, side="right") - 1, 0, len(plan_t) - 1)]
    # the longest run of records with no finger on the object
    gap, longest = 0.0, 0.0
    dt = np.diff(t, prepend=t[0])
    for on, h in zip(touching, dt):
        gap = 0.0 if on else gap + h
        longest = max(longest, gap)
    below = float(np.max(ref_p[:, 2] - sim["object_pos"][:, 2], initial=0.0))
    stopped = "stop_reason" in sim
    # a run stopped with no finger on the object at its end: the object was falling
    falling = stopped and not bool(touching[-1])
    dropped = bool(longest > DROP_TIME or below > DROP_DEPTH or falling)
    sat = np.abs(sim["tau"]) >= SATURATION * tau_max[None]
    out = {
        "position_error_max": float(pos_err.max()),
        "position_error_final": float(pos_err[-1]),
        "orientation_error_max_deg": float(rot_err.max()),
        "orientation_error_final_deg": float(rot_err[-1]),
        "dropped": dropped,
        "no_contact_longest": float(longest),
        "below_plan_max": below,
        "torque_saturated_fraction": float(sat.any(axis=1).mean()),
        "torque_ratio_max": float((np.abs(sim["tau"]) / tau_max[None]).max()),
        "hand_penetration_max": float(sim["hand_penetration"].max(initial=0.0)),
        "stopped": stopped,
        "blow_up": bool(stopped and not falling),
    }
    if stopped:
        out.update(stop_time=float(sim["stop_time"]), stop_reason=str(sim["stop_reason"]))
    ok = (not stopped and out["position_error_final"] <= FINAL_POS_TOL
          and out["orientation_error_final_deg"] <= FINAL_ROT_TOL_DEG
          and out["position_error_max"] <= MAX_POS_TOL
          and out["orientation_error_max_deg"] <= MAX_ROT_TOL_DEG and not dropped)
    out["success"] = bool(ok)
    out["cause"] = "" if ok else cause(out)
    return out


def cause(out: dict[str, Any]) -> str:
    """The likeliest reason a run failed, from its figures."""
    if out.get("blow_up"):
        return f"blow-up at {out['stop_time']:.3f} s: {out['stop_reason']}; run stopped"
    if out["dropped"]:
        fell = (f"; falling, {out['stop_reason']}, run stopped at {out['stop_time']:.3f} s"
                if out.get("stopped") else "")
        return (f"dropped (no finger on the object for {out['no_contact_longest']:.2f} s, "
                f"{out['below_plan_max'] * 1e3:.1f} mm below the plan{fell})")
    if out["torque_saturated_fraction"] > 0.05:
        return (f"torque saturation ({out['torque_saturated_fraction'] * 100:.0f} % of the "
                f"run)")
    if out["hand_penetration_max"] > 1e-3:
        return f"finger collision ({out['hand_penetration_max'] * 1e3:.1f} mm)"
    return (f"slip: object off the plan by {out['position_error_max'] * 1e3:.1f} mm and "
            f"{out['orientation_error_max_deg']:.1f} deg")
