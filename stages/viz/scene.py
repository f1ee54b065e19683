"""3-D replays as MCAP files for Foxglove: ``foxglove.SceneUpdate`` messages (JSON encoding
with a JSON Schema), one per frame, on the topic ``/scene``.

Entities are built from a few primitives of the Foxglove scene schema: triangle lists (object
surfaces), spheres (contact points), arrows (forces), line strips (paths), cubes (tables).
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from stages.geometry import so3

TOPIC = "/scene"
SCHEMA_NAME = "foxglove.SceneUpdate"
TF_TOPIC = "/tf"
TF_SCHEMA_NAME = "foxglove.FrameTransforms"


def _obj(props: dict) -> dict:
    return {"type": "object", "properties": props}


_NUM = {"type": "number"}
_VEC3 = _obj({"x": _NUM, "y": _NUM, "z": _NUM})
_QUAT = _obj({"x": _NUM, "y": _NUM, "z": _NUM, "w": _NUM})
_POSE = _obj({"position": _VEC3, "orientation": _QUAT})
_COLOR = _obj({"r": _NUM, "g": _NUM, "b": _NUM, "a": _NUM})
_TIME = _obj({"sec": {"type": "integer", "minimum": 0},
              "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}})
_ARR = lambda item: {"type": "array", "items": item}  # noqa: E731
#: the subset of foxglove.SceneUpdate this project writes, as a JSON Schema
SCHEMA = {
    "title": SCHEMA_NAME,
    "type": "object",
    "properties": {
        "deletions": _ARR(_obj({"timestamp": _TIME, "type": {"type": "integer"},
                                "id": {"type": "string"}})),
        "entities": _ARR(_obj({
            "timestamp": _TIME, "frame_id": {"type": "string"}, "id": {"type": "string"},
            "lifetime": _obj({"sec": {"type": "integer"}, "nsec": {"type": "integer"}}),
            "frame_locked": {"type": "boolean"},
            "metadata": _ARR(_obj({"key": {"type": "string"}, "value": {"type": "string"}})),
            "arrows": _ARR(_obj({"pose": _POSE, "shaft_length": _NUM, "shaft_diameter": _NUM,
                                 "head_length": _NUM, "head_diameter": _NUM,
                                 "color": _COLOR})),
            "cubes": _ARR(_obj({"pose": _POSE, "size": _VEC3, "color": _COLOR})),
            "spheres": _ARR(_obj({"pose": _POSE, "size": _VEC3, "color": _COLOR})),
            "lines": _ARR(_obj({"type": {"type": "integer"}, "pose": _POSE,
                                "thickness": _NUM, "scale_invariant": {"type": "boolean"},
                                "points": _ARR(_VEC3), "color": _COLOR,
                                "colors": _ARR(_COLOR), "indices": _ARR({"type": "integer"})})),
            "triangles": _ARR(_obj({"pose": _POSE, "points": _ARR(_VEC3), "color": _COLOR,
                                    "colors": _ARR(_COLOR),
                                    "indices": _ARR({"type": "integer"})})),
        })),
    },
}


def vec3(v: Sequence[float]) -> dict:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def quat(q: Sequence[float]) -> dict:
    return {"x": float(q[0]), "y": float(q[1]), "z": float(q[2]), "w": float(q[3])}


def pose(pos: Sequence[float] = (0, 0, 0), q: Sequence[float] = (0, 0, 0, 1)) -> dict:
    return {"position": vec3(pos), "orientation": quat(q)}


def color(r: float, g: float, b: float, a: float = 1.0) -> dict:
    return {"r": float(r), "g": float(g), "b": float(b), "a": float(a)}


def stamp(t: float) -> dict:
    sec = int(np.floor(t))
    return {"sec": sec, "nsec": int(round((t - sec) * 1e9)) % 1_000_000_000}


def entity(eid: str, t: float, frame_id: str = "world", **prims: Any) -> dict:
    e = {"timestamp": stamp(t), "frame_id": frame_id, "id": eid,
         "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": False, "metadata": []}
    for kind in ("arrows", "cubes", "spheres", "lines", "triangles"):
        e[kind] = prims.get(kind, [])
    return e


def triangles(vertices: np.ndarray, faces: np.ndarray, pos, q, rgba) -> dict:
    return {"pose": pose(pos, q), "points": [vec3(v) for v in vertices], "color": color(*rgba),
            "colors": [], "indices": [int(i) for i in np.asarray(faces).ravel()]}


def sphere(pos, diameter: float, rgba) -> dict:
    return {"pose": pose(pos), "size": vec3([diameter] * 3), "color": color(*rgba)}


def cube(pos, size, rgba, q=(0, 0, 0, 1)) -> dict:
    return {"pose": pose(pos, q), "size": vec3(size), "color": color(*rgba)}


def arrow(tail, vector, rgba, diameter: float = 0.002) -> dict | None:
    """An arrow from ``tail`` along ``vector`` (its length is the arrow's length)."""
    v = np.asarray(vector, dtype=float)
    length = float(np.linalg.norm(v))
    if length < 1e-9:
        return None
    d = v / length
    # rotation taking +x to d
    axis = np.cross([1.0, 0.0, 0.0], d)
    s = np.linalg.norm(axis)
    if s < 1e-12:
        q = so3.identity() if d[0] > 0 else so3.from_axis_angle(np.array([0, 0, 1.0]), np.pi)
    else:
        q = so3.from_axis_angle(axis / s, np.arctan2(s, d[0]))
    head = min(0.3 * length, 0.01)
    return {"pose": pose(tail, q), "shaft_length": length - head, "shaft_diameter": diameter,
            "head_length": head, "head_diameter": 2.5 * diameter, "color": color(*rgba)}


def line_strip(points: np.ndarray, rgba, thickness: float = 0.001) -> dict:
    return {"type": 0, "pose": pose(), "thickness": thickness, "scale_invariant": False,
            "points": [vec3(p) for p in points], "color": color(*rgba), "colors": [],
            "indices": []}


def surface_mesh(shape: Any, resolution: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """A triangle mesh of a shape's surface: its own mesh, or a latitude-longitude grid of
    directions projected onto the surface (the shapes here are convex, so this is exact at the
    vertices)."""
    if getattr(shape, "kind", "") == "mesh":
        return shape.vertices, shape.triangles
    nlat, nlon = resolution, 2 * resolution
    lat = np.linspace(0, np.pi, nlat + 1)
    lon = np.linspace(0, 2 * np.pi, nlon, endpoint=False)
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    d = np.stack([np.sin(la) * np.cos(lo), np.sin(la) * np.sin(lo), np.cos(la)], axis=-1)
    far = 10.0 * shape.bounding_radius()
    verts = shape.project(d.reshape(-1, 3) * far)[0]
    idx = np.arange((nlat + 1) * nlon).reshape(nlat + 1, nlon)
    a, b = idx[:-1], np.roll(idx[:-1], -1, axis=1)
    c, e = idx[1:], np.roll(idx[1:], -1, axis=1)
    faces = np.concatenate([np.stack([a, c, b], -1).reshape(-1, 3),
                            np.stack([b, c, e], -1).reshape(-1, 3)])
    return verts, faces


#: foxglove.FrameTransforms: frames of moving bodies (links) that entities are placed in
TF_SCHEMA = {
    "title": TF_SCHEMA_NAME,
    "type": "object",
    "properties": {"transforms": _ARR(_obj({
        "timestamp": _TIME, "parent_frame_id": {"type": "string"},
        "child_frame_id": {"type": "string"}, "translation": _VEC3, "rotation": _QUAT}))},
}


def transform(t: float, parent: str, child: str, pos, q) -> dict:
    return {"timestamp": stamp(t), "parent_frame_id": parent, "child_frame_id": child,
            "translation": vec3(pos), "rotation": quat(q)}


#: joint states as a plain JSON channel (names, positions, speeds, efforts; SI units), which
#: Foxglove plots by field
JOINTS_TOPIC = "/joint_states"
JOINTS_SCHEMA_NAME = "handdesign.JointState"
JOINTS_SCHEMA = {
    "title": JOINTS_SCHEMA_NAME, "type": "object",
    "properties": {"timestamp": {"type": "object"},
                   "name": {"type": "array", "items": {"type": "string"}},
                   "position": {"type": "array", "items": {"type": "number"}},
                   "velocity": {"type": "array", "items": {"type": "number"}},
                   "effort": {"type": "array", "items": {"type": "number"}}},
}


class SceneWriter:
    """Writes one SceneUpdate per call of :meth:`frame` (and, with :meth:`transforms`,
    FrameTransforms on ``/tf`` for entities placed in moving frames)."""

    def __init__(self, path: Path) -> None:
        from mcap.writer import Writer

        self._fh = open(path, "wb")
        self._w = Writer(self._fh)
        self._w.start(profile="", library="handdesign")
        sid = self._w.register_schema(name=SCHEMA_NAME, encoding="jsonschema",
                                      data=json.dumps(SCHEMA).encode())
        self._cid = self._w.register_channel(topic=TOPIC, message_encoding="json",
                                             schema_id=sid)
        self._tf = None
        self._joints = None
        self.count = 0

    def transforms(self, t: float, transforms: Iterable[dict]) -> None:
        if self._tf is None:
            sid = self._w.register_schema(name=TF_SCHEMA_NAME, encoding="jsonschema",
                                          data=json.dumps(TF_SCHEMA).encode())
            self._tf = self._w.register_channel(topic=TF_TOPIC, message_encoding="json",
                                                schema_id=sid)
        ns = int(round(t * 1e9))
        self._w.add_message(channel_id=self._tf, log_time=ns, publish_time=ns,
                            data=json.dumps({"transforms": list(transforms)},
                                            separators=(",", ":")).encode(),
                            sequence=self.count)

    def joints(self, t: float, names: Sequence[str], position: Sequence[float],
               velocity: Sequence[float], effort: Sequence[float]) -> None:
        if self._joints is None:
            sid = self._w.register_schema(name=JOINTS_SCHEMA_NAME, encoding="jsonschema",
                                          data=json.dumps(JOINTS_SCHEMA).encode())
            self._joints = self._w.register_channel(topic=JOINTS_TOPIC,
                                                    message_encoding="json", schema_id=sid)
        ns = int(round(t * 1e9))
        msg = {"timestamp": stamp(t), "name": list(names),
               "position": [float(v) for v in position],
               "velocity": [float(v) for v in velocity], "effort": [float(v) for v in effort]}
        self._w.add_message(channel_id=self._joints, log_time=ns, publish_time=ns,
                            data=json.dumps(msg, separators=(",", ":")).encode(),
                            sequence=self.count)

    def frame(self, t: float, entities: Iterable[dict]) -> None:
        ns = int(round(t * 1e9))
        msg = {"deletions": [], "entities": list(entities)}
        self._w.add_message(channel_id=self._cid, log_time=ns, publish_time=ns,
                            data=json.dumps(msg, separators=(",", ":")).encode(),
                            sequence=self.count)
        self.count += 1

    def close(self) -> None:
        self._w.finish()
        self._fh.close()

    def __enter__(self) -> "SceneWriter":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def read_messages(path: Path) -> list[tuple[str, str, dict]]:
    """(schema name, topic, decoded message) of every message, for checks."""
    from mcap.reader import make_reader

    out = []
    with open(path, "rb") as fh:
        for schema, channel, message in make_reader(fh).iter_messages():
            out.append((schema.name if schema else "", channel.topic,
                        json.loads(message.data)))
    return out
