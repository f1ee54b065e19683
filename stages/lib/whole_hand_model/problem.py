"""The whole-hand problem of 000 ("Step 3: Whole Hand Optimization"): variables and shared
state.

The morphology is fixed. Over every frame the variables are the floating ones (object pose,
contact forces, contact points on the object, contact invariants; see
:mod:`stages.lib.floating_model.problem`) followed by the joint coordinates q_t of the hand and, per
hand contact, the contact point u_tj on its fingertip (an offset from the tip centre in the
last link's frame). The contact invariants c come from the floating plan and are held (their
bounds are equal): 000 re-optimises the motion for the hand, not the contact schedule.

Each hand contact j is made by finger ``finger_of_contact[j]``; the point of that finger in
contact is p_tj = R_b (tip_t + R_tip,t u_tj) + b in the world (palm pose R_b, b).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from stages.lib.floating_model.problem import FloatingModel, FloatingState
from stages.lib.hands.kinematics import ChainState, finger_fk, point_jacobian, tip_point
from stages.lib.hands.morphology import Finger, Hand


def coupling_matrix(f: Finger) -> np.ndarray:
    """C (joints, dof) with joint angles theta = C q."""
    C = np.zeros((f.joints, f.dof))
    C[np.arange(f.joints), f.source] = f.ratio
    return C


@dataclass
class WholeHandModel:
    floating: FloatingModel
    hand: Hand
    base_R: np.ndarray  # palm orientation in the world
    base_p: np.ndarray
    finger_of_contact: np.ndarray  # (N_h,) finger making each hand contact
    c: np.ndarray  # (T, N) contact invariants (held)
    eps: float = 5e-4  # knot of the penalty g (m)
    lam: float = 1e-3  # damping of the least-squares force fit (m)
    obstacles: list = field(default_factory=list)  # collision bodies besides the object

    @property
    def T(self) -> int:
        return self.floating.T

    @property
    def Nh(self) -> int:
        return self.floating.n_hand

    @property
    def nq(self) -> int:
        return self.hand.nq

    @property
    def n_floating(self) -> int:
        return self.floating.layout.n

    @property
    def n(self) -> int:
        return self.n_floating + self.T * self.nq + 3 * self.T * self.Nh

    def Q(self, t: np.ndarray, a: np.ndarray | int = 0) -> np.ndarray:
        """Column of coordinate a of q_t."""
        return self.n_floating + self.nq * np.asarray(t) + np.asarray(a)

    def U(self, t: np.ndarray, j: np.ndarray) -> np.ndarray:
        """First column of u_tj."""
        return self.n_floating + self.T * self.nq + 3 * (np.asarray(t) * self.Nh
                                                         + np.asarray(j))

    def split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        nf, T = self.n_floating, self.T
        q = x[nf:nf + T * self.nq].reshape(T, self.nq)
        u = x[nf + T * self.nq:].reshape(T, self.Nh, 3)
        return x[:nf], q, u

    def join(self, xf: np.ndarray, q: np.ndarray, u: np.ndarray) -> np.ndarray:
        return np.concatenate([np.ravel(xf), np.ravel(q), np.ravel(u)])


@dataclass
class ContactKinematics:
    """One hand contact over all frames (world frame unless named otherwise)."""

    finger: int
    cols: np.ndarray  # (dof,) offsets of the finger's coordinates within q_t
    p: np.ndarray  # (T, 3) the fingertip point in contact
    J: np.ndarray  # (T, 3, dof) d p / d q (world)
    J_palm: np.ndarray  # (T, 3, dof) the same in the palm frame
    R_tip: np.ndarray  # (T, 3, 3) last link's orientation
    axes: np.ndarray  # (T, 3, dof) d (rotation of the last link) / d q, world
    u: np.ndarray  # (T, 3) offset on the fingertip, last-link frame


class WholeHandState:
    """Everything the terms share for one x."""

    def __init__(self, model: WholeHandModel, x: np.ndarray) -> None:
        self.model = model
        xf, self.q, self.u = model.split(x)
        self.floating = FloatingState(model.floating, xf)
        Rb, bp = model.base_R, model.base_p
        hand = model.hand
        self.chains: list[ChainState] = []
        for f, s in zip(hand.fingers, hand.q_slices()):
            self.chains.append(finger_fk(f, self.q[:, s]))
        self.contacts: list[ContactKinematics] = []
        slices = hand.q_slices()
        for j, i in enumerate(model.finger_of_contact):
            f, st, s = hand.fingers[int(i)], self.chains[int(i)], slices[int(i)]
            u = self.u[:, j]
            p_palm = tip_point(st, u)
            J_palm = point_jacobian(st, p_palm, f)
            # every joint turns the last link about its axis: d R_tip = [w] R_tip
            axes = np.einsum("tka,kd->tad", st.w, coupling_matrix(f))
            self.contacts.append(ContactKinematics(
                int(i), np.arange(s.start, s.stop), p_palm @ Rb.T + bp, Rb @ J_palm, J_palm,
                Rb @ st.R_tip, Rb @ axes, u))
