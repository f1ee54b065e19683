"""3-D replays as MCAP files for Foxglove, written with the Foxglove SDK (``foxglove-sdk``), so
every message is one of Foxglove's official schemas, protobuf-encoded, with the schema's
FileDescriptorSet stored in the file:

- ``/scene``: ``foxglove.SceneUpdate``, one per frame (every entity of the frame, so a player
  that seeks shows the frame whole);
- ``/tf``: ``foxglove.FrameTransforms``, the frames the entities are placed in, one message per
  frame;
- ``/joint_states``: ``foxglove.JointStates`` (name, position, velocity, effort per joint, SI).

The helpers below build the scene's primitives (triangle lists, spheres, cylinders, cubes,
arrows, line strips) from numpy arrays.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np
from foxglove import Context, open_mcap
from foxglove import messages as fm
from foxglove.channels import FrameTransformsChannel, JointStatesChannel, SceneUpdateChannel
from foxglove.mcap import MCAPWriteOptions

from stages.lib.geometry import so3

TOPIC = "/scene"
TF_TOPIC = "/tf"
JOINTS_TOPIC = "/joint_states"
#: topic -> the official schema its messages follow
SCHEMAS = {TOPIC: "foxglove.SceneUpdate", TF_TOPIC: "foxglove.FrameTransforms",
           JOINTS_TOPIC: "foxglove.JointStates"}

#: a cylinder primitive's axis is its z; a link's is its x
_Z_TO_X = so3.from_axis_angle(np.array([0.0, 1.0, 0.0]), np.pi / 2)


def vec3(v: Sequence[float]) -> fm.Vector3:
    return fm.Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def point3(v: Sequence[float]) -> fm.Point3:
    return fm.Point3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def quat(q: Sequence[float]) -> fm.Quaternion:
    return fm.Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))


def pose(pos: Sequence[float] = (0, 0, 0), q: Sequence[float] = (0, 0, 0, 1)) -> fm.Pose:
    return fm.Pose(position=vec3(pos), orientation=quat(q))


def color(r: float, g: float, b: float, a: float = 1.0) -> fm.Color:
    return fm.Color(r=float(r), g=float(g), b=float(b), a=float(a))


def stamp(t: float) -> fm.Timestamp:
    ns = nanoseconds(t)
    return fm.Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def nanoseconds(t: float) -> int:
    return int(round(float(t) * 1e9))


def entity(eid: str, t: float, frame_id: str = "world", **prims: Any) -> fm.SceneEntity:
    """An entity of primitives (``arrows``, ``cubes``, ``spheres``, ``cylinders``, ``lines``,
    ``triangles``) in ``frame_id``; one in a moving frame is locked to it, so it follows the
    frame's transforms between its own updates."""
    return fm.SceneEntity(timestamp=stamp(t), frame_id=frame_id, id=eid,
                          frame_locked=frame_id != "world", **prims)


def triangles(vertices: np.ndarray, faces: np.ndarray, rgba: Sequence[float],
              pos: Sequence[float] = (0, 0, 0), q: Sequence[float] = (0, 0, 0, 1)
              ) -> fm.TriangleListPrimitive:
    return fm.TriangleListPrimitive(pose=pose(pos, q), points=[point3(v) for v in vertices],
                                    color=color(*rgba),
                                    indices=[int(i) for i in np.asarray(faces).ravel()])


def sphere(pos: Sequence[float], diameter: float, rgba: Sequence[float]) -> fm.SpherePrimitive:
    return fm.SpherePrimitive(pose=pose(pos), size=vec3([diameter] * 3), color=color(*rgba))


def cube(pos: Sequence[float], size: Sequence[float], rgba: Sequence[float],
         q: Sequence[float] = (0, 0, 0, 1)) -> fm.CubePrimitive:
    return fm.CubePrimitive(pose=pose(pos, q), size=vec3(size), color=color(*rgba))


def cylinder(pos: Sequence[float], q: Sequence[float], diameter: float, height: float,
             rgba: Sequence[float]) -> fm.CylinderPrimitive:
    """A cylinder about its pose's z axis."""
    return fm.CylinderPrimitive(pose=pose(pos, q), size=vec3([diameter, diameter, height]),
                                bottom_scale=1.0, top_scale=1.0, color=color(*rgba))


def capsule_along_x(length: float, radius: float, rgba: Sequence[float]
                    ) -> dict[str, list[Any]]:
    """A capsule from the frame's origin along its +x (a link as the URDF, MJCF and collision
    model have it): a cylinder and a sphere at each end, or one sphere for a zero length."""
    spheres = [sphere([0, 0, 0], 2 * radius, rgba)]
    if length <= 0:
        return {"spheres": spheres}
    spheres.append(sphere([length, 0, 0], 2 * radius, rgba))
    return {"spheres": spheres,
            "cylinders": [cylinder([0.5 * length, 0, 0], _Z_TO_X, 2 * radius, length, rgba)]}


def arrow(tail: Sequence[float], vector: Sequence[float], rgba: Sequence[float],
          diameter: float = 0.002) -> fm.ArrowPrimitive | None:
    """An arrow from ``tail`` along ``vector`` (its length is the arrow's length)."""
    v = np.asarray(vector, dtype=float)
    length = float(np.linalg.norm(v))
    if length < 1e-9:
        return None
    d = v / length
    # the arrow primitive points along its +x: rotate +x onto d
    axis = np.cross([1.0, 0.0, 0.0], d)
    s = np.linalg.norm(axis)
    if s < 1e-12:
        q = so3.identity() if d[0] > 0 else so3.from_axis_angle(np.array([0, 0, 1.0]), np.pi)
    else:
        q = so3.from_axis_angle(axis / s, np.arctan2(s, d[0]))
    head = min(0.3 * length, 0.01)
    return fm.ArrowPrimitive(pose=pose(tail, q), shaft_length=length - head,
                             shaft_diameter=diameter, head_length=head,
                             head_diameter=2.5 * diameter, color=color(*rgba))


def line_strip(points: np.ndarray, rgba: Sequence[float], thickness: float = 0.001
               ) -> fm.LinePrimitive:
    return fm.LinePrimitive(type=fm.LinePrimitiveLineType.LineStrip, pose=pose(),
                            thickness=thickness, points=[point3(p) for p in points],
                            color=color(*rgba))


def transform(t: float, parent: str, child: str, pos: Sequence[float],
              q: Sequence[float]) -> fm.FrameTransform:
    return fm.FrameTransform(timestamp=stamp(t), parent_frame_id=parent, child_frame_id=child,
                             translation=vec3(pos), rotation=quat(q))


class SceneWriter:
    """One MCAP file: :meth:`frame` writes a SceneUpdate, :meth:`transforms` a FrameTransforms,
    :meth:`joints` a JointStates, each at time ``t`` (s). A writer has its own SDK context, so
    two writers in one process never share a channel."""

    def __init__(self, path: Path) -> None:
        self._ctx = Context()
        # no compression threads of its own: the pipeline runs stages in parallel already
        self._w = open_mcap(str(path), allow_overwrite=True, context=self._ctx,
                            writer_options=MCAPWriteOptions(compression_threads=0))
        self._scene = SceneUpdateChannel(TOPIC, context=self._ctx)
        self._tf: FrameTransformsChannel | None = None
        self._joints: JointStatesChannel | None = None
        self.count = 0

    def frame(self, t: float, entities: Iterable[fm.SceneEntity]) -> None:
        self._scene.log(fm.SceneUpdate(entities=list(entities)), log_time=nanoseconds(t))
        self.count += 1

    def transforms(self, t: float, transforms: Iterable[fm.FrameTransform]) -> None:
        if self._tf is None:
            self._tf = FrameTransformsChannel(TF_TOPIC, context=self._ctx)
        self._tf.log(fm.FrameTransforms(transforms=list(transforms)), log_time=nanoseconds(t))

    def joints(self, t: float, names: Sequence[str], position: Sequence[float],
               velocity: Sequence[float] | None = None,
               effort: Sequence[float | None] | None = None) -> None:
        """Joint states; a value that is None (or a missing array) is left unset."""
        if self._joints is None:
            self._joints = JointStatesChannel(JOINTS_TOPIC, context=self._ctx)
        n = len(names)
        vel = [None] * n if velocity is None else velocity
        eff = [None] * n if effort is None else effort
        states = [fm.JointState(name=nm, position=float(p),
                                velocity=None if v is None else float(v),
                                effort=None if e is None else float(e))
                  for nm, p, v, e in zip(names, position, vel, eff)]
        self._joints.log(fm.JointStates(timestamp=stamp(t), joints=states),
                         log_time=nanoseconds(t))

    def attach(self, name: str, media_type: str, data: bytes) -> None:
        """A file carried in the MCAP (the hand's URDF, so the replay is self-contained)."""
        self._w.attach(log_time=0, create_time=0, name=name, media_type=media_type, data=data)

    def close(self) -> None:
        self._w.close()

    def __enter__(self) -> "SceneWriter":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
