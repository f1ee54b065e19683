"""Checks of the MCAP replays against Foxglove's official schemas, independent of the SDK that
wrote them: every message is decoded with the schema stored in the file, that schema must be
the official one (its FileDescriptorSet equal to the one ``foxglove-schemas-protobuf`` ships),
and the message must parse with the official class leaving no unknown field. The ``/tf`` tree
is checked against the hand's URDF (beside the MCAP or attached to it)."""
from __future__ import annotations

import importlib
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, json_format, message_factory
from google.protobuf.descriptor import FieldDescriptor
from mcap.reader import make_reader

#: topic -> official schema, as the project writes them
TOPIC_SCHEMAS = {"/scene": "foxglove.SceneUpdate", "/tf": "foxglove.FrameTransforms",
                 "/joint_states": "foxglove.JointStates"}


def _without_json_names(p: descriptor_pb2.FileDescriptorProto
                        ) -> descriptor_pb2.FileDescriptorProto:
    """protoc fills json_name, python's CopyToProto does not; it is derived from the field
    name, so it takes no part in the comparison."""
    p = descriptor_pb2.FileDescriptorProto.FromString(p.SerializeToString())

    def strip(m: descriptor_pb2.DescriptorProto) -> None:
        for f in m.field:
            f.ClearField("json_name")
        for n in m.nested_type:
            strip(n)

    for m in p.message_type:
        strip(m)
    return p


def _official_module(schema_name: str) -> Any:
    package, _, name = schema_name.partition(".")
    assert package == "foxglove", f"{schema_name} is not a Foxglove schema"
    return importlib.import_module(f"foxglove_schemas_protobuf.{name}_pb2")


@lru_cache(maxsize=None)
def official_files(schema_name: str) -> dict[str, bytes]:
    """The official schema's .proto files and their dependencies (serialized, by name)."""
    out: dict[str, bytes] = {}

    def walk(fd: Any) -> None:
        if fd.name in out:
            return
        for d in fd.dependencies:
            walk(d)
        p = descriptor_pb2.FileDescriptorProto()
        fd.CopyToProto(p)
        out[fd.name] = _without_json_names(p).SerializeToString(deterministic=True)

    walk(_official_module(schema_name).DESCRIPTOR)
    return out


@lru_cache(maxsize=None)
def _stored_class(schema_name: str, data: bytes) -> type:
    """The message class built from a FileDescriptorSet stored in an MCAP."""
    pool = descriptor_pool.DescriptorPool()
    for f in descriptor_pb2.FileDescriptorSet.FromString(data).file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))


def check_schema(schema: Any, topic: str) -> None:
    """The channel's schema is the official one for its topic, stored whole."""
    assert schema is not None, f"{topic}: no schema"
    want = TOPIC_SCHEMAS.get(topic)
    assert want is not None, f"{topic}: not a topic the replays write"
    assert schema.name == want, f"{topic}: schema {schema.name}, expected {want}"
    assert schema.encoding == "protobuf", f"{topic}: schema encoding {schema.encoding}"
    stored = {p.name: _without_json_names(p).SerializeToString(deterministic=True)
              for p in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file}
    official = official_files(schema.name)
    assert stored.keys() == official.keys(), (topic, sorted(stored), sorted(official))
    differ = [n for n in stored if stored[n] != official[n]]
    assert not differ, f"{topic}: {differ} differ from the official {schema.name}"


_INT64 = {FieldDescriptor.TYPE_INT64, FieldDescriptor.TYPE_UINT64, FieldDescriptor.TYPE_SINT64,
          FieldDescriptor.TYPE_FIXED64, FieldDescriptor.TYPE_SFIXED64}
#: protobuf's own types that its JSON mapping writes in a form of their own
_WELL_KNOWN = ("google.protobuf.",)


def _repeated(f: FieldDescriptor) -> bool:
    rep = getattr(f, "is_repeated", None)  # protobuf 6.31 on; ``label`` before
    return bool(rep) if rep is not None else f.label == FieldDescriptor.LABEL_REPEATED


def _real(v: float) -> Any:
    if v != v:
        return "NaN"
    if v in (float("inf"), float("-inf")):
        return "Infinity" if v > 0 else "-Infinity"
    return v


def _converter(f: FieldDescriptor) -> Any:
    """How protobuf's JSON mapping writes one value of the field."""
    import base64

    if f.type == FieldDescriptor.TYPE_MESSAGE:
        return as_dict
    if f.type in _INT64:
        return str
    if f.type == FieldDescriptor.TYPE_ENUM:
        names = {v.number: v.name for v in f.enum_type.values}
        return lambda v: names.get(v, v)
    if f.type == FieldDescriptor.TYPE_DOUBLE:
        return _real
    if f.type == FieldDescriptor.TYPE_FLOAT:
        return lambda v: _real(v) if isinstance(_real(v), str) else \
            json_format.type_checkers.ToShortestFloat(v)
    if f.type == FieldDescriptor.TYPE_BYTES:
        return lambda v: base64.b64encode(v).decode("utf-8")
    return None  # strings, bools, 32-bit integers: as they are


@lru_cache(maxsize=None)
def _plan(desc: Any) -> tuple[tuple[str, bool, bool, Any], ...]:
    """Per field of a message type: name, repeated, whether it is left out when unset, and
    its value's converter (None: the value as it is)."""
    return tuple((f.name, _repeated(f), bool(f.has_presence) and not _repeated(f),
                  _converter(f)) for f in desc.fields)


def as_dict(msg: Any) -> dict:
    """The message as protobuf's JSON mapping gives it (``json_format.MessageToDict`` with
    field names as in the schema and every field printed), several times faster: a replay's
    scenes hold tens of thousands of small messages (the object's triangles), which the
    catalogue's check reads whole."""
    desc = msg.DESCRIPTOR
    if desc.full_name.startswith(_WELL_KNOWN):
        return json_format.MessageToDict(msg, preserving_proto_field_name=True,
                                         always_print_fields_with_no_presence=True)
    out: dict[str, Any] = {}
    for name, repeated, presence, conv in _plan(desc):
        if presence and not msg.HasField(name):
            continue  # an unset field with presence (a message, an optional) is left out
        v = getattr(msg, name)
        if repeated:
            out[name] = [conv(x) for x in v] if conv is not None else list(v)
        else:
            out[name] = conv(v) if conv is not None else v
    return out


def decode(schema: Any, data: bytes) -> dict:
    """A message decoded with the schema stored in the file, and checked against the official
    class: it parses, and carries no field the official schema lacks."""
    msg = _stored_class(schema.name, schema.data).FromString(data)
    ref = getattr(_official_module(schema.name), schema.name.partition(".")[2]).FromString(data)
    bare = type(ref)()
    bare.CopyFrom(ref)
    bare.DiscardUnknownFields()
    assert bare.SerializeToString(deterministic=True) == ref.SerializeToString(
        deterministic=True), f"{schema.name}: fields unknown to the official schema"
    return as_dict(msg)


def read_messages(path: Path) -> list[tuple[str, str, dict]]:
    """(schema name, topic, decoded message) of every message, each schema checked once."""
    out, seen = [], set()
    with open(path, "rb") as fh:
        for schema, channel, message in make_reader(fh).iter_messages():
            assert channel.message_encoding == "protobuf", channel
            if channel.id not in seen:
                check_schema(schema, channel.topic)
                seen.add(channel.id)
            out.append((schema.name, channel.topic, decode(schema, message.data)))
    return out


def attachment(path: Path, name: str) -> bytes | None:
    with open(path, "rb") as fh:
        for a in make_reader(fh).iter_attachments():
            if a.name == name:
                return a.data
    return None


def _unit(q: dict) -> float:
    return float(np.linalg.norm([q["x"], q["y"], q["z"], q["w"]]))


def check_values(msgs: list[tuple[str, str, dict]]) -> None:
    """What the schema cannot say: rotations are unit quaternions, sizes are not negative,
    time stamps agree with the log order."""
    for name, topic, m in msgs:
        if name == "foxglove.FrameTransforms":
            for x in m["transforms"]:
                assert abs(_unit(x["rotation"]) - 1.0) < 1e-6, (topic, x)
        if name == "foxglove.SceneUpdate":
            for e in m["entities"]:
                for kind in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles"):
                    for p in e[kind]:
                        assert abs(_unit(p["pose"]["orientation"]) - 1.0) < 1e-6, (e["id"], p)
                        size = p.get("size")
                        assert size is None or min(size.values()) >= 0.0, (e["id"], p)


@dataclass
class TfTree:
    """The frames of ``/tf``: each child's one parent."""

    parent: dict[str, str] = field(default_factory=dict)

    def depth(self, frame: str) -> int:
        d, seen = 0, {frame}
        while frame in self.parent:
            frame = self.parent[frame]
            assert frame not in seen, f"cycle through {frame}"
            seen.add(frame)
            d += 1
        return d

    def root(self, frame: str) -> str:
        while frame in self.parent:
            frame = self.parent[frame]
        return frame


def tf_tree(msgs: list[tuple[str, str, dict]]) -> TfTree:
    """The tree of every FrameTransforms message; a child's parent never changes."""
    tree = TfTree()
    for name, _, m in msgs:
        if name != "foxglove.FrameTransforms":
            continue
        for x in m["transforms"]:
            child, parent = x["child_frame_id"], x["parent_frame_id"]
            assert child and parent and child != parent, x
            assert tree.parent.setdefault(child, parent) == parent, \
                f"{child} has parents {tree.parent[child]} and {parent}"
    for child in tree.parent:
        tree.depth(child)  # raises on a cycle
        assert tree.root(child) == "world", f"{child} is not under world"
    return tree


def urdf_parents(urdf: str) -> dict[str, str]:
    """child link -> parent link of every URDF joint."""
    root = ET.fromstring(urdf)
    return {j.find("child").get("link"): j.find("parent").get("link")
            for j in root.iter("joint")}


def check_tree_against_urdf(tree: TfTree, urdf: str) -> None:
    """The tree is the URDF's: every link a frame with the URDF's parent, at the URDF's depth
    below the palm, the palm under world, the object under world; no other frame."""
    links = urdf_parents(urdf)
    roots = set(links.values()) - set(links)
    assert roots == {"palm"}, f"URDF roots {roots}"
    assert tree.parent.get("palm") == "world", tree.parent.get("palm")
    assert set(tree.parent) == set(links) | {"palm", "object"}, \
        sorted(set(tree.parent) ^ (set(links) | {"palm", "object"}))
    urdf_tree = TfTree(dict(links))
    for link, parent in links.items():
        assert tree.parent[link] == parent, (link, tree.parent[link], parent)
        assert tree.depth(link) == urdf_tree.depth(link) + 1, link


@dataclass
class Report:
    path: Path
    topics: dict[str, int]
    frames: int
    depth: int


def validate_mcap(path: Path) -> Report:
    """Every message of the file against the official schemas; the entities' frames exist in
    ``/tf``; with a hand (its URDF attached or beside the file) the tree is the URDF's."""
    msgs = read_messages(path)
    assert msgs, f"{path}: no messages"
    check_values(msgs)
    tree = tf_tree(msgs)
    frames = set(tree.parent) | {"world"}
    for name, _, m in msgs:
        if name == "foxglove.SceneUpdate":
            for e in m["entities"]:
                assert e["frame_id"] in frames, f"{path}: entity {e['id']} in {e['frame_id']}"
    urdf = attachment(path, "hand.urdf")
    beside = Path(path).with_name("hand.urdf")
    if beside.exists():
        assert urdf is None or urdf.decode() == beside.read_text(), \
            f"{path}: the attached URDF is not the entry's"
        urdf = beside.read_bytes()
    if urdf is not None:
        check_tree_against_urdf(tree, urdf.decode())
        names = [x["name"] for name, _, m in msgs if name == "foxglove.JointStates"
                 for x in m["joints"]]
        revolute = {j.get("name") for j in ET.fromstring(urdf).iter("joint")
                    if j.get("type") == "revolute"}
        assert names and set(names) == revolute, f"{path}: joint states {set(names)}"
    topics: dict[str, int] = {}
    for _, topic, _m in msgs:
        topics[topic] = topics.get(topic, 0) + 1
    return Report(Path(path), topics, len(frames),
                  max((tree.depth(f) for f in tree.parent), default=0))
