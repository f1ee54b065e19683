"""The hand and the object over time as a Foxglove scene.

``/tf`` carries the URDF's kinematic tree (stages/lib/hands/export.py) with its link names:
``world -> palm -> <finger>_link0 -> <finger>_link1 -> ... -> <finger>_tip``, each link under
its parent joint's parent link, plus ``world -> object``. Each link is drawn in its own frame
as the capsule the URDF, MJCF and collision model have (a cylinder and two spheres), each tip
as its sphere, the palm as its disc, the object as its surface in the ``object`` frame. The
contact points and the contact forces (arrows) are in the world frame. ``/joint_states`` has
one state per URDF joint (``<finger>_j<i>``): its angle, and its speed and torque where given.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from stages.lib.geometry import so3
from stages.lib.hands.export import joint_names, to_urdf
from stages.lib.hands.morphology import Finger, Hand
from stages.lib.geometry.mesh import surface_mesh
from stages.lib.viz import scene as fx

LINK_RGBA = (0.25, 0.35, 0.8, 1.0)
TIP_RGBA = (0.25, 0.35, 0.8, 0.9)
PALM_RGBA = (0.5, 0.5, 0.55, 0.6)
OBJECT_RGBA = (0.8, 0.6, 0.3, 0.8)
#: the palm disc's thickness, as the URDF draws it (below the palm frame's xy plane)
PALM_THICKNESS = 0.004


def link_transforms(hand: Hand, q: np.ndarray) -> list[tuple[str, str, np.ndarray, np.ndarray]]:
    """(parent, child, translation (T, 3), rotation (T, 4)) of every URDF joint, the child in
    its parent's frame, in chain order; q (T, nq) the hand's coordinates."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    T = len(q)
    out = []
    for f, s in zip(hand.fingers, hand.q_slices()):
        angles = f.joint_angles(q[:, s])
        parent = "palm"
        for i in range(f.joints):
            # the URDF joint: a fixed origin, then a rotation about its axis
            turn = so3.from_axis_angle(f.axes[i], angles[:, i])
            if i == 0:
                pos, rot = np.broadcast_to(f.base_pos, (T, 3)), so3.mul(f.base_quat, turn)
            else:
                pos, rot = np.broadcast_to([f.lengths[i - 1], 0.0, 0.0], (T, 3)), turn
            child = f"{f.name}_link{i}"
            out.append((parent, child, pos, rot))
            parent = child
        out.append((parent, f"{f.name}_tip",
                    np.broadcast_to([f.lengths[-1], 0.0, 0.0], (T, 3)), so3.identity((T,))))
    return out


def _leaders(f: Finger) -> np.ndarray:
    """Whether each joint is the first its coordinate drives (the one its torque is given on;
    the others follow it, as URDF mimic joints)."""
    first = np.zeros(f.joints, dtype=bool)
    first[np.unique(f.source, return_index=True)[1]] = True
    return first


def joint_states(hand: Hand, q: np.ndarray, qd: np.ndarray | None, tau: np.ndarray | None
                 ) -> tuple[list[str], np.ndarray, np.ndarray | None, list[list[float | None]]
                            | None]:
    """Per URDF joint over time: names, angles (T, J), speeds (T, J) and torques (T, J, None
    on a coupled joint's followers), from the coordinates' q, qd and tau (T, nq)."""
    pos, vel, lead = [], [], []
    for f, s in zip(hand.fingers, hand.q_slices()):
        pos.append(f.joint_angles(q[:, s]))
        if qd is not None:
            vel.append(f.joint_angles(qd[:, s]))  # linear in the coordinates
        lead.append(_leaders(f))
    effort = None
    if tau is not None:
        src = np.concatenate([f.source + s.start for f, s in zip(hand.fingers, hand.q_slices())])
        on = np.concatenate(lead)
        effort = [[float(tau[k, src[j]]) if on[j] else None for j in range(len(src))]
                  for k in range(len(tau))]
    return (joint_names(hand), np.concatenate(pos, axis=1),
            None if qd is None else np.concatenate(vel, axis=1), effort)


def hand_entities(hand: Hand, t: float) -> list[Any]:
    """The palm, each link and each tip, in their own frames."""
    ents = [fx.entity("palm", t, frame_id="palm", cylinders=[
        fx.cylinder([0, 0, -0.5 * PALM_THICKNESS], (0, 0, 0, 1), 2 * hand.palm_radius,
                    PALM_THICKNESS, PALM_RGBA)])]
    for f in hand.fingers:
        for i in range(f.joints):
            name = f"{f.name}_link{i}"
            ents.append(fx.entity(name, t, frame_id=name,
                                  **fx.capsule_along_x(float(f.lengths[i]), f.link_radius,
                                                       LINK_RGBA)))
        ents.append(fx.entity(f"{f.name}_tip", t, frame_id=f"{f.name}_tip", spheres=[
            fx.sphere([0, 0, 0], 2 * f.tip_radius, TIP_RGBA)]))
    return ents


def write_scene(path: Path, hand: Hand, q: np.ndarray, t: np.ndarray, shape: Any,
                object_pos: np.ndarray, object_quat: np.ndarray, contacts: np.ndarray,
                forces: np.ndarray, c: np.ndarray, base_p: np.ndarray, base_q: np.ndarray,
                force_length: float, qd: np.ndarray | None = None,
                tau: np.ndarray | None = None) -> int:
    """One frame per row of q (T, nq): contacts, forces (T, N, 3) in the world frame, the force
    on the object drawn from its contact point, ``force_length`` metres per newton; c (T, N)
    whether each contact is on. qd, tau (T, nq): coordinate speeds and torques, if known."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    t = np.asarray(t, dtype=float)
    verts, faces = surface_mesh(shape, 16)
    chain = link_transforms(hand, q)
    names, pos, vel, eff = joint_states(hand, q, qd, tau)
    with fx.SceneWriter(path) as w:
        w.attach("hand.urdf", "application/xml", to_urdf(hand).encode())
        for k, tk in enumerate(t):
            tfs = [fx.transform(tk, "world", "palm", base_p, base_q),
                   fx.transform(tk, "world", "object", object_pos[k], object_quat[k])]
            tfs += [fx.transform(tk, p, ch, x[k], r[k]) for p, ch, x, r in chain]
            ents = [fx.entity("object", tk, frame_id="object",
                              triangles=[fx.triangles(verts, faces, OBJECT_RGBA)])]
            ents += hand_entities(hand, tk)
            arrows, spheres = [], []
            for j in range(contacts.shape[1]):
                on = c[k, j] > 0.5
                spheres.append(fx.sphere(contacts[k, j], 0.004, (0.9, 0.1, 0.1, 1.0) if on
                                         else (0.6, 0.6, 0.6, 0.6)))
                a = fx.arrow(contacts[k, j], force_length * forces[k, j] * c[k, j],
                             (0.1, 0.7, 0.2, 1.0))
                if a is not None:
                    arrows.append(a)
            ents.append(fx.entity("contacts", tk, spheres=spheres, arrows=arrows))
            w.transforms(tk, tfs)
            w.joints(tk, names, pos[k], None if vel is None else vel[k],
                     None if eff is None else eff[k])
            w.frame(tk, ents)
        return w.count
