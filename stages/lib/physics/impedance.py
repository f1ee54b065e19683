"""``ObjectImpedance``: Wimböck et al.'s object-level impedance controller (their eq. 5),

    tau = -D(theta) theta' - J_H^T dV/dx + g(theta),

over the fingertips x of the fingers that carry a contact in the plan
(stages.lib.physics.virtual_object has the frame and the potentials). The terms:

- The desired virtual frame at time t is the frame of the planned fingertips at t. It is
  rigidly attached to the object where the tips stick, and it also carries what rolling adds.
  An optional step (``step``: at a time, a rotation vector in the virtual frame's axes and a
  translation in world axes) is added on top; this is how Wimböck et al.'s experiments are run.
- The connecting springs' rest lengths are the planned tips' distances to the planned frame's
  origin, shortened by the preload over the spring stiffness (stages.lib.physics.preload: the
  smallest balanced squeeze that keeps every fingertip force inside a narrowed friction
  cone).
- g(theta) is MuJoCo's bias force on the hand's coordinates. The object's weight is carried
  in equal shares by the fingers in contact (fed forward through their Jacobians). Wimböck et
  al. leave the weight to the object stiffness; that costs m g / K_t of sag.
- The damping is Wimböck et al.'s design (their eqs. 23-26). J_tot stacks the virtual frame's
  velocity (the error's rate in the frame, and the body angular velocity) and the connecting
  distances' rates. M_ii is 1 / diag(J_tot M^-1 J_tot^T) plus the object's mass and inertia on
  the first six rows. Then D_ii = 2 xi sqrt(M_ii K_ii), capped per group, and
  D = J_tot^T diag(D_ii) J_tot.
- Generalisations, stated: a joint damping ``joint_damping`` on every coordinate. When the
  fingers have more coordinates than the 6 + N the controller shapes, the rest (the null
  space) would otherwise be held by nothing, whereas a real drive has friction there.
- Fingers that carry no contact hold their planned joint angles under joint PD
  (stages.lib.physics.controllers.Track's law).
- A finger can be lifted (``lift``: a finger's index among the virtual-object fingers, a
  start and an end time, a distance). Its rest length grows by the distance and its weight
  share passes to the others. This is Wimböck et al.'s claim of stability when a finger loses
  contact.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from stages.lib.geometry import so3
from stages.lib.physics.controllers import Plan, Track
from stages.lib.physics.preload import Preload
from stages.lib.physics.virtual_object import frame, potentials


@dataclass
class Step:
    at: float
    rotation: np.ndarray  # (3,) rotation vector, virtual frame axes (rad)
    translation: np.ndarray  # (3,) world (m)


@dataclass
class Lift:
    finger: int
    start: float
    end: float
    distance: float


@dataclass
class ObjectImpedance:
    fingers: np.ndarray  # the hand's fingers that make the virtual object
    t: np.ndarray  # (T,) plan frames
    des_pos: Plan  # (T, 3) desired virtual frame origin
    des_quat: np.ndarray  # (T, 4)
    rest: Plan  # (T, N) connecting rest lengths
    share: Plan  # (T, N, 3) -> flattened (T, 3N): weight carried per fingertip (N)
    object_quat: np.ndarray  # (T, 4) the plan's object orientation (for its inertia)
    object_mass: float
    object_inertia: np.ndarray  # (3, 3) body frame
    K_t: np.ndarray
    K_r: np.ndarray
    K_c: np.ndarray
    xi: float
    damping_max: np.ndarray  # (3,) translation, rotation, connecting
    joint_damping: float
    hold: Track | None  # joint PD for the fingers outside the virtual object
    hold_mask: np.ndarray  # (nq,) coordinates under that PD
    step: Step | None = None
    lift: Lift | None = None
    preload: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))  # (T, N) N
    preload_infeasible: int = 0
    _last: tuple | None = None

    name = "object_impedance"

    @classmethod
    def from_plan(cls, scene: Any, plan: Mapping[str, np.ndarray], params: Mapping[str, Any],
                  mu: float, track_params: Mapping[str, Any]) -> "ObjectImpedance":
        """From the whole-hand plan's arrays and ``stage.simulate.object_impedance``."""
        hand_contacts = np.flatnonzero(~np.asarray(plan["contact_is_environment"], bool))
        finger_of = np.asarray(plan["finger_of_contact"], int)
        fingers = np.unique(finger_of)
        n = len(fingers)
        if n < 3:
            raise ValueError(f"stage.simulate.controller=object_impedance needs at least 3 "
                             f"fingers in contact; the plan has {n}")
        t, q = np.asarray(plan["t"], float), np.asarray(plan["q"], float)
        tips = scene.tip_positions(q)[:, fingers]  # (T, N, 3)
        frames = [frame(x) for x in tips]
        pos = np.array([f.pos for f in frames])
        quat = so3.continuous(np.array([so3.from_matrix(f.R) for f in frames]))
        # per finger: its contact's activity and inward normal
        T = len(t)
        active = np.zeros((T, n), bool)
        n_in = np.zeros((T, n, 3))
        for j, c in enumerate(hand_contacts):
            i = int(np.searchsorted(fingers, finger_of[j]))
            on = np.asarray(plan["contact_c"])[:, c] > 0.5
            active[:, i] |= on
            n_in[on, i] = -np.asarray(plan["contact_normal_world"])[on, c]
        m = float(scene.model.body_mass[scene.object_body])
        weight = -m * np.asarray(scene.model.opt.gravity, float)  # the hand's upward share
        k_active = np.maximum(active.sum(axis=1), 1)
        share = np.where(active[:, :, None], weight[None, None] / k_active[:, None, None], 0.0)
        d = tips - pos[:, None]
        dist = np.linalg.norm(d, axis=2)
        u = d / dist[:, :, None]
        solver = Preload(n)
        margin = float(params["friction_margin"]) * float(mu)
        f = np.zeros((T, n))
        bad = 0
        for k in range(T):
            f[k], ok = solver.solve(u[k], n_in[k], share[k], active[k], margin,
                                    float(params["preload_min"]), float(params["preload_max"]))
            bad += not ok
        K_c = np.full(n, float(params["K_conn"]))
        rest = dist - f / K_c
        hold_mask = np.zeros(scene.hand.nq, bool)
        for i, s in enumerate(scene.hand.q_slices()):
            hold_mask[s] = i not in set(fingers.tolist())
        hold = (Track.from_plan(scene, t, q, np.asarray(plan["joint_torque"], float),
                                track_params) if hold_mask.any() else None)
        I = np.asarray(scene.model.body_inertia[scene.object_body], float)
        iq = np.asarray(scene.model.body_iquat[scene.object_body], float)
        Ri = so3.to_matrix(np.array([iq[1], iq[2], iq[3], iq[0]]))
        step = params.get("step")
        lift = params.get("lift")
        return cls(
            fingers=fingers, t=t, des_pos=Plan(t, pos), des_quat=quat, rest=Plan(t, rest),
            share=Plan(t, share.reshape(T, -1)), object_quat=np.asarray(plan["object_quat"]),
            object_mass=m, object_inertia=Ri @ np.diag(I) @ Ri.T,
            K_t=np.broadcast_to(np.asarray(params["K_t"], float), (3,)).copy(),
            K_r=np.broadcast_to(np.asarray(params["K_r"], float), (3,)).copy(),
            K_c=K_c, xi=float(params["xi"]),
            damping_max=np.asarray(params["damping_max"], float),
            joint_damping=float(params["joint_damping"]), hold=hold, hold_mask=hold_mask,
            step=None if not step else Step(float(step["at"]),
                                            np.asarray(step["rotation"], float),
                                            np.asarray(step["translation"], float)),
            lift=None if not lift else Lift(int(lift["finger"]), float(lift["start"]),
                                            float(lift["end"]), float(lift["distance"])),
            preload=f, preload_infeasible=bad)

    def planned(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The planned fingertips' virtual frame at t (origin, rotation matrix)."""
        tc = float(np.clip(t, self.t[0], self.t[-1]))
        k = int(np.clip(np.searchsorted(self.t, tc, side="right") - 1, 0, len(self.t) - 2))
        s = (tc - self.t[k]) / (self.t[k + 1] - self.t[k])
        return (self.des_pos.at(t)[0].copy(),
                so3.to_matrix(so3.slerp(self.des_quat[k], self.des_quat[k + 1], s)))

    def desired(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The desired frame (origin, rotation matrix), rest lengths and weight shares at t."""
        pos, R = self.planned(t)
        rest = self.rest.at(t)[0].copy()
        share = self.share.at(t)[0].reshape(-1, 3).copy()
        if self.step is not None and t >= self.step.at:
            R = R @ so3.to_matrix(so3.exp(self.step.rotation))
            pos = pos + self.step.translation
        if self.lift is not None and self.lift.start <= t < self.lift.end:
            i = self.lift.finger
            rest[i] += self.lift.distance
            others = np.arange(len(rest)) != i
            if share[others].any():
                share[others] += share[i] / others.sum()
            share[i] = 0.0
        return pos, R, rest, share

    def object_reference(self, t: np.ndarray, plan_t: np.ndarray, plan_pos: np.ndarray,
                         plan_quat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The object's pose at times t (K,) carried rigidly with the desired frame: the
        planned pose where no step is commanded, else the planned pose moved by the step
        about the frame. Fingertips that roll make the object turn otherwise; that is
        measured against this reference."""
        k = np.clip(np.searchsorted(plan_t, t, side="right") - 1, 0, len(plan_t) - 2)
        s = np.clip((t - plan_t[k]) / (plan_t[k + 1] - plan_t[k]), 0.0, 1.0)
        p_obj = (1 - s)[:, None] * plan_pos[k] + s[:, None] * plan_pos[k + 1]
        q_obj = so3.slerp(plan_quat[k], plan_quat[k + 1], s)
        pos, quat = p_obj.copy(), q_obj.copy()
        for j, tj in enumerate(t):
            p_v, R_v = self.planned(float(tj))
            p_d, R_d = self.desired(float(tj))[:2]
            dR = R_d @ R_v.T
            pos[j] = p_d + dR @ (p_obj[j] - p_v)
            quat[j] = so3.mul(so3.from_matrix(dR), q_obj[j])
        return pos, quat

    def __call__(self, t: float, scene: Any) -> np.ndarray:
        x, J = scene.tips()
        x, J = x[self.fingers], J[self.fingers]  # (N, 3), (N, 3, nq)
        n = len(self.fingers)
        JH = J.reshape(3 * n, -1)
        pos, R_des, rest, share = self.desired(t)
        fr = frame(x)
        P = potentials(x, pos, R_des, self.K_t, self.K_r, self.K_c, rest, fr)
        q, qd = scene.hand_q()
        # the damping design: inertia seen by each shaped coordinate, object included
        J_tot = np.vstack([P.J_t, P.J_r, P.J_conn]) @ JH  # (6 + N, nq)
        M = scene.mass_matrix()
        A = J_tot @ np.linalg.solve(M, J_tot.T)
        lam = 1.0 / np.maximum(np.diag(A), 1e-12)
        tc = float(np.clip(t, self.t[0], self.t[-1]))
        k = int(np.clip(np.searchsorted(self.t, tc, side="right") - 1, 0, len(self.t) - 1))
        Rv = fr.R.T @ so3.to_matrix(self.object_quat[k])
        lam[:3] += self.object_mass
        lam[3:6] += np.diag(Rv @ self.object_inertia @ Rv.T)
        K = np.concatenate([self.K_t, self.K_r, self.K_c])
        cap = np.concatenate([np.full(3, self.damping_max[0]), np.full(3, self.damping_max[1]),
                              np.full(n, self.damping_max[2])])
        D = np.minimum(2.0 * self.xi * np.sqrt(lam * K), cap)
        tau = (-JH.T @ P.grad - J_tot.T @ (D * (J_tot @ qd)) - self.joint_damping * qd
               + np.einsum("nij,ni->j", J, share) + scene.hand_bias())
        if self.hold is not None:
            tau[self.hold_mask] = self.hold(t, scene)[self.hold_mask]
        self._last = (P, fr, pos, R_des, lam)
        return tau

    @property
    def last(self) -> dict[str, np.ndarray]:
        """The last step's signals (Wimböck et al.'s m_O, f_O and connecting forces, the
        virtual frame and its desired pose, the shaped coordinates' inertia), as the loop
        records them."""
        if self._last is None:
            return {}
        P, fr, pos, R_des, lam = self._last
        return {"f_O": P.f_O, "m_O": P.m_O, "f_conn": P.f_conn, "frame_pos": fr.pos,
                "frame_quat": so3.from_matrix(fr.R), "des_pos": pos,
                "des_quat": so3.from_matrix(R_des), "inertia": lam}
