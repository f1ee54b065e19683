"""Hand models out: URDF (written as XML, validated by loading it in pinocchio and MuJoCo),
MJCF through MuJoCo's MjSpec, and the pinocchio model built from the URDF.

Link i of a finger is a capsule along its x axis from its joint to the next joint (in the
URDF a cylinder with a sphere at each end); the tip is
a sphere of ``tip_radius`` centred at the end of the last link, with a frame / site
``<finger>_tip`` there; its usable surface is the front hemisphere (+x of the last link).
Inertias come from capsules of the hand's density. A joint's speed limit is the URDF's
``velocity``; MuJoCo has no speed or acceleration limit of its own, so the MJCF carries both
as ``<custom><numeric name="<joint>_limits" data="v_max a_max"/>`` for a controller to read.
Both carry the joints' torque limits: the URDF's ``effort``, and in the MJCF a torque actuator
per joint coordinate (the simulation's, :func:`add_actuators`).
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np

from stages.lib.geometry import so3
from stages.lib.geometry.shapes import Capsule
from stages.lib.hands.morphology import Hand

#: the palm plate's thickness below the palm plane (m)
PALM_THICKNESS = 0.004

#: z to x: a capsule built along z, laid along the link's x axis
_Z_TO_X = so3.to_matrix(so3.from_axis_angle(np.array([0.0, 1.0, 0.0]), np.pi / 2))


def _fmt(v: Any) -> str:
    return " ".join(f"{float(x):.12g}" for x in np.atleast_1d(v))


def link_inertia(length: float, radius: float, density: float
                 ) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, centre of mass (link frame) and inertia about it of a capsule link along x."""
    m, I = Capsule(radius, 0.5 * length).mass_properties(density)
    return m, np.array([0.5 * length, 0.0, 0.0]), _Z_TO_X @ I @ _Z_TO_X.T


def joint_names(hand: Hand) -> list[str]:
    return [f"{f.name}_j{i}" for f in hand.fingers for i in range(f.joints)]


def _joint_limits(f, i: int) -> tuple[float, float]:
    a, b = f.q_min[f.source[i]] * f.ratio[i], f.q_max[f.source[i]] * f.ratio[i]
    return (min(a, b), max(a, b))


def _rate_limits(f, i: int) -> tuple[float, float]:
    """Joint i's speed and acceleration limits, from its coordinate's through the coupling."""
    k, r = f.source[i], abs(float(f.ratio[i]))
    return float(f.v_max[k]) * r, float(f.a_max[k]) * r


def _leader(f, i: int) -> int | None:
    """The first joint driven by the same coordinate, if joint i follows it."""
    first = int(np.flatnonzero(f.source == f.source[i])[0])
    return None if first == i else first


def tip_frames(hand: Hand) -> list[str]:
    return [f"{f.name}_tip" for f in hand.fingers]


def to_urdf(hand: Hand) -> str:
    robot = ET.Element("robot", name=hand.name)

    def inertial(parent: ET.Element, m: float, com: np.ndarray, I: np.ndarray) -> None:
        el = ET.SubElement(parent, "inertial")
        ET.SubElement(el, "origin", xyz=_fmt(com), rpy="0 0 0")
        ET.SubElement(el, "mass", value=f"{m:.12g}")
        ET.SubElement(el, "inertia", ixx=f"{I[0, 0]:.12g}", ixy=f"{I[0, 1]:.12g}",
                      ixz=f"{I[0, 2]:.12g}", iyy=f"{I[1, 1]:.12g}", iyz=f"{I[1, 2]:.12g}",
                      izz=f"{I[2, 2]:.12g}")

    def shape(parent: ET.Element, xyz, rpy, geom: str, **attrs: str) -> None:
        for kind in ("visual", "collision"):
            el = ET.SubElement(parent, kind)
            ET.SubElement(el, "origin", xyz=_fmt(xyz), rpy=_fmt(rpy))
            ET.SubElement(ET.SubElement(el, "geometry"), geom, **attrs)

    palm = ET.SubElement(robot, "link", name="palm")
    t = PALM_THICKNESS
    m_palm = hand.density * np.pi * hand.palm_radius**2 * t
    r2 = hand.palm_radius**2
    inertial(palm, m_palm, np.zeros(3),
             np.diag([m_palm * (3 * r2 + t * t) / 12, m_palm * (3 * r2 + t * t) / 12,
                      m_palm * r2 / 2]))
    shape(palm, [0, 0, -t / 2], [0, 0, 0], "cylinder",
          radius=f"{hand.palm_radius:.12g}", length=f"{t:.12g}")
    for f in hand.fingers:
        parent = "palm"
        for i in range(f.joints):
            child = f"{f.name}_link{i}"
            j = ET.SubElement(robot, "joint", name=f"{f.name}_j{i}", type="revolute")
            ET.SubElement(j, "parent", link=parent)
            ET.SubElement(j, "child", link=child)
            if i == 0:
                ET.SubElement(j, "origin", xyz=_fmt(f.base_pos), rpy=_fmt(so3.to_rpy(f.base_quat)))
            else:
                ET.SubElement(j, "origin", xyz=_fmt([f.lengths[i - 1], 0, 0]), rpy="0 0 0")
            ET.SubElement(j, "axis", xyz=_fmt(f.axes[i]))
            lo, hi = _joint_limits(f, i)
            ET.SubElement(j, "limit", lower=f"{lo:.12g}", upper=f"{hi:.12g}",
                          effort=f"{f.tau_max[f.source[i]]:.12g}",
                          velocity=f"{_rate_limits(f, i)[0]:.12g}")
            lead = _leader(f, i)
            if lead is not None:
                ET.SubElement(j, "mimic", joint=f"{f.name}_j{lead}",
                              multiplier=f"{f.ratio[i] / f.ratio[lead]:.12g}", offset="0")
            link = ET.SubElement(robot, "link", name=child)
            m, com, I = link_inertia(f.lengths[i], f.link_radius, hand.density)
            inertial(link, m, com, I)
            if f.lengths[i] > 0:
                # a capsule, as the MJCF and the collision checks have it: URDF has no
                # capsule, so a cylinder (first, as readers of one shape take it) and a
                # sphere at each end
                shape(link, com, [0, np.pi / 2, 0], "cylinder",
                      radius=f"{f.link_radius:.12g}", length=f"{f.lengths[i]:.12g}")
                for end in (0.0, f.lengths[i]):
                    shape(link, [end, 0, 0], [0, 0, 0], "sphere",
                          radius=f"{f.link_radius:.12g}")
            parent = child
        tip = ET.SubElement(robot, "joint", name=f"{f.name}_tip_joint", type="fixed")
        ET.SubElement(tip, "parent", link=parent)
        ET.SubElement(tip, "child", link=f"{f.name}_tip")
        ET.SubElement(tip, "origin", xyz=_fmt([f.lengths[-1], 0, 0]), rpy="0 0 0")
        tl = ET.SubElement(robot, "link", name=f"{f.name}_tip")
        mt = hand.density * 2.0 / 3.0 * np.pi * f.tip_radius**3
        inertial(tl, mt, np.zeros(3), np.eye(3) * 0.4 * mt * f.tip_radius**2)
        shape(tl, [0, 0, 0], [0, 0, 0], "sphere", radius=f"{f.tip_radius:.12g}")
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def add_hand(spec: Any, parent: Any, hand: Hand, pos: Any = (0.0, 0.0, 0.0),
             quat: Any = (0.0, 0.0, 0.0, 1.0)) -> Any:
    """The hand into an MjSpec under body ``parent``, its palm at (pos, quat (x, y, z, w)) in
    the parent's frame; returns the palm body. Joint ranges are in radians: the spec's
    compiler must say so (``spec.compiler.degree = False``)."""
    import mujoco

    q = np.asarray(quat, dtype=float)
    palm = parent.add_body(name="palm", pos=[float(v) for v in pos],
                           quat=[q[3], q[0], q[1], q[2]])  # MuJoCo is w-first
    palm.add_geom(name="palm", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                  size=[hand.palm_radius, 0.002, 0], pos=[0, 0, -0.002], density=hand.density)
    for f in hand.fingers:
        body = palm
        for i in range(f.joints):
            if i == 0:
                b = f.base_quat
                body = body.add_body(name=f"{f.name}_link{i}", pos=f.base_pos.tolist(),
                                     quat=[b[3], b[0], b[1], b[2]])
            else:
                body = body.add_body(name=f"{f.name}_link{i}",
                                     pos=[float(f.lengths[i - 1]), 0.0, 0.0])
            lo, hi = _joint_limits(f, i)
            body.add_joint(name=f"{f.name}_j{i}", type=mujoco.mjtJoint.mjJNT_HINGE,
                           axis=f.axes[i].tolist(), range=[float(lo), float(hi)],
                           limited=mujoco.mjtLimited.mjLIMITED_TRUE)
            spec.add_numeric(name=f"{f.name}_j{i}_limits", data=list(_rate_limits(f, i)))
            lead = _leader(f, i)
            if lead is not None:  # a coupled joint follows its leader
                spec.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, name1=f"{f.name}_j{i}",
                                  name2=f"{f.name}_j{lead}",
                                  data=[0.0, float(f.ratio[i] / f.ratio[lead])] + [0.0] * 10)
            L = float(f.lengths[i])
            if L > 0:
                body.add_geom(name=f"{f.name}_link{i}", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                              fromto=[0, 0, 0, L, 0, 0], size=[f.link_radius, 0, 0],
                              density=hand.density)
            else:
                body.add_geom(name=f"{f.name}_link{i}", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                              size=[f.link_radius, 0, 0], density=hand.density)
        L = float(f.lengths[-1])
        body.add_geom(name=f"{f.name}_tip", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                      size=[f.tip_radius, 0, 0], pos=[L, 0, 0], density=hand.density)
        body.add_site(name=f"{f.name}_tip", pos=[L, 0, 0])
    return palm


def add_actuators(spec: Any, hand: Hand) -> None:
    """A torque actuator per joint coordinate, ``<finger>_q<d>``, its control the
    coordinate's torque within +-tau_max (N m), in the hand's coordinate order. A coupled
    coordinate drives its first joint (the leader, angle ratio * q_d), so its joint torque is
    tau_d / ratio; the coupling's equality carries the followers."""
    import mujoco

    for f in hand.fingers:
        for d in range(f.dof):
            lead = int(np.flatnonzero(f.source == d)[0])
            spec.add_actuator(name=f"{f.name}_q{d}", target=f"{f.name}_j{lead}",
                              trntype=mujoco.mjtTrn.mjTRN_JOINT,
                              gear=[1.0 / float(f.ratio[lead]), 0, 0, 0, 0, 0],
                              ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
                              ctrlrange=[-float(f.tau_max[d]), float(f.tau_max[d])])


def to_mjcf(hand: Hand) -> str:
    """The hand as MJCF, built with MuJoCo's MjSpec (the palm fixed to the world), with the
    torque actuators the simulation drives it with (:func:`add_actuators`)."""
    import mujoco

    spec = mujoco.MjSpec()
    spec.modelname = hand.name
    spec.compiler.degree = False  # joint ranges in radians
    add_hand(spec, spec.worldbody, hand)
    add_actuators(spec, hand)
    spec.compile()
    return spec.to_xml()


def pinocchio_model(hand: Hand) -> Any:
    """The pinocchio Model of the hand (from its URDF), with a frame per fingertip centre."""
    import pinocchio as pin

    return pin.buildModelFromXML(to_urdf(hand))


def write(hand: Hand, out_dir: Path) -> dict[str, Path]:
    out_dir = Path(out_dir)
    paths = {"urdf": out_dir / "hand.urdf", "mjcf": out_dir / "hand.xml"}
    paths["urdf"].write_text(to_urdf(hand))
    paths["mjcf"].write_text(to_mjcf(hand))
    return paths
