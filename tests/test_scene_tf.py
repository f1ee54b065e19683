"""The hand replays' /tf tree is the exported URDF's: composing its transforms from world to a
link gives the pose pinocchio computes from the URDF; the joint states are the URDF's joints;
every message follows Foxglove's official schemas, and the checker catches files that do not."""
from __future__ import annotations

import numpy as np
import pytest
from mcap.writer import Writer

from stages.lib.geometry import so3
from stages.lib.geometry.shapes import make_shape
from stages.lib.hands.export import to_urdf
from stages.lib.hands.morphology import random_hand
from stages.lib.viz.hand_scene import write_scene
from tests.mcap_check import (TfTree, check_tree_against_urdf, read_messages, tf_tree,
                              validate_mcap)
from tests.test_hand_kinematics import load_hand

HANDS = ["dlr2", "human", "random"]


def make(name: str):
    return random_hand(np.random.default_rng(3), 3) if name == "random" else load_hand(name)


def scene(tmp_path, hand, T: int = 4):
    rng = np.random.default_rng(11)
    q = hand.q_min + (hand.q_max - hand.q_min) * rng.uniform(size=(T, hand.nq))
    t = 0.1 * np.arange(T)
    base_p, base_q = rng.normal(size=3) * 0.1, so3.normalize(rng.normal(size=4))
    obj_p, obj_q = rng.normal(size=(T, 3)) * 0.05, so3.normalize(rng.normal(size=(T, 4)))
    contacts, forces = rng.normal(size=(T, 2, 3)) * 0.05, rng.normal(size=(T, 2, 3))
    qd, tau = rng.normal(size=q.shape), rng.normal(size=q.shape)
    path = tmp_path / "scene.mcap"
    n = write_scene(path, hand, q, t, make_shape({"shape": "sphere", "radius": 0.03}), obj_p,
                    obj_q, contacts, forces, np.ones((T, 2)), base_p, base_q, 0.01, qd=qd,
                    tau=tau)
    assert n == T
    return path, q, qd, tau, base_p, base_q, obj_p, obj_q


def _matrix(x: dict) -> np.ndarray:
    r, p = x["rotation"], x["translation"]
    M = np.eye(4)
    M[:3, :3] = so3.to_matrix(np.array([r["x"], r["y"], r["z"], r["w"]]))
    M[:3, 3] = [p["x"], p["y"], p["z"]]
    return M


def world_poses(transforms: list[dict]) -> dict[str, np.ndarray]:
    """Each frame's pose in the world, composed along its chain of parents."""
    by_child = {x["child_frame_id"]: x for x in transforms}
    out = {"world": np.eye(4)}

    def pose(frame: str) -> np.ndarray:
        if frame not in out:
            x = by_child[frame]
            out[frame] = pose(x["parent_frame_id"]) @ _matrix(x)
        return out[frame]

    for child in by_child:
        pose(child)
    return out


@pytest.mark.parametrize("name", HANDS)
def test_tf_chain_gives_pinocchios_pose_of_every_urdf_link(tmp_path, name):
    import pinocchio as pin

    hand = make(name)
    path, q, *_, base_p, base_q, obj_p, obj_q = scene(tmp_path, hand)
    tfs = [m for s, _, m in read_messages(path) if s == "foxglove.FrameTransforms"]
    assert len(tfs) == len(q)
    model = pin.buildModelFromXML(to_urdf(hand))
    data = model.createData()
    palm = np.eye(4)
    palm[:3, :3], palm[:3, 3] = so3.to_matrix(base_q), base_p
    for k, msg in enumerate(tfs):
        got = world_poses(msg["transforms"])
        qp = np.zeros(model.nq)
        for f, s in zip(hand.fingers, hand.q_slices()):
            for i, a in enumerate(f.joint_angles(q[k, s])):
                qp[model.joints[model.getJointId(f"{f.name}_j{i}")].idx_q] = a
        pin.framesForwardKinematics(model, data, qp)
        links = [f"{f.name}_link{i}" for f in hand.fingers for i in range(f.joints)]
        links += [f"{f.name}_tip" for f in hand.fingers]
        for link in links:
            want = palm @ data.oMf[model.getFrameId(link, pin.BODY)].homogeneous
            assert np.abs(got[link] - want).max() < 1e-9, (k, link)
        assert np.abs(got["object"][:3, 3] - obj_p[k]).max() < 1e-12
        assert so3.quatdist(so3.from_matrix(got["object"][:3, :3]), obj_q[k]) < 1e-9


@pytest.mark.parametrize("name", HANDS)
def test_joint_states_are_the_urdf_joints(tmp_path, name):
    hand = make(name)
    path, q, qd, tau, *_ = scene(tmp_path, hand)
    js = [m for s, _, m in read_messages(path) if s == "foxglove.JointStates"]
    assert len(js) == len(q)
    for k, msg in enumerate(js):
        got = {x["name"]: x for x in msg["joints"]}
        assert len(got) == sum(f.joints for f in hand.fingers)
        for f, s in zip(hand.fingers, hand.q_slices()):
            angle, speed = f.joint_angles(q[k, s]), f.joint_angles(qd[k, s])
            for i in range(f.joints):
                x = got[f"{f.name}_j{i}"]
                assert x["position"] == pytest.approx(angle[i], abs=1e-12)
                assert x["velocity"] == pytest.approx(speed[i], abs=1e-12)
                leader = int(np.flatnonzero(f.source == f.source[i])[0]) == i
                # a coordinate's torque is on its first joint; a follower has none
                assert ("effort" in x) == leader
                if leader:
                    assert x["effort"] == pytest.approx(tau[k, s][f.source[i]], abs=1e-12)


@pytest.mark.parametrize("name", HANDS)
def test_every_message_follows_the_official_schemas(tmp_path, name):
    path, q, *_ = scene(tmp_path, make(name))
    report = validate_mcap(path)
    assert report.topics == {"/scene": len(q), "/tf": len(q), "/joint_states": len(q)}
    # world -> palm -> links -> tip
    assert report.depth == 2 + max(f.joints for f in make(name).fingers)


def test_a_flat_tree_is_not_the_urdfs(tmp_path):
    hand = make("random")
    path, *_ = scene(tmp_path, hand)
    tree = tf_tree(read_messages(path))
    check_tree_against_urdf(tree, to_urdf(hand))
    flat = TfTree({c: ("world" if c in ("palm", "object") else "palm") for c in tree.parent})
    with pytest.raises(AssertionError):
        check_tree_against_urdf(flat, to_urdf(hand))


def _write_one(path, schema_name: str, encoding: str, schema: bytes, data: bytes,
               topic: str = "/scene") -> None:
    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start()
        sid = w.register_schema(name=schema_name, encoding=encoding, data=schema)
        cid = w.register_channel(topic=topic, message_encoding=encoding.replace("jsonschema",
                                                                                "json"),
                                 schema_id=sid)
        w.add_message(channel_id=cid, log_time=0, publish_time=0, data=data)
        w.finish()


def test_the_checker_rejects_unofficial_schemas_and_fields(tmp_path):
    from foxglove import messages as fm
    from google.protobuf import descriptor_pb2

    official = fm.SceneUpdate.get_schema().data
    msg = fm.SceneUpdate(entities=[fm.SceneEntity(id="a", frame_id="world")]).encode()
    good = tmp_path / "good.mcap"
    _write_one(good, "foxglove.SceneUpdate", "protobuf", official, msg)
    assert validate_mcap(good).topics == {"/scene": 1}
    # a hand-written JSON schema, as the replays had before
    bad = tmp_path / "json.mcap"
    _write_one(bad, "foxglove.SceneUpdate", "jsonschema", b'{"type": "object"}',
               b'{"entities": []}')
    # a schema missing a field of the official one
    fds = descriptor_pb2.FileDescriptorSet.FromString(official)
    entity = next(f for f in fds.file if f.name == "foxglove/SceneEntity.proto")
    del entity.message_type[0].field[-1]
    short = tmp_path / "short.mcap"
    _write_one(short, "foxglove.SceneUpdate", "protobuf", fds.SerializeToString(), msg)
    # a field the official schema lacks: number 99, a varint (its tag 99 << 3 = 0x98 0x06)
    extra = tmp_path / "extra.mcap"
    _write_one(extra, "foxglove.SceneUpdate", "protobuf", official, msg + bytes([0x98, 6, 1]))
    # the right schema on the wrong topic
    topic = tmp_path / "topic.mcap"
    _write_one(topic, "foxglove.SceneUpdate", "protobuf", official, msg, topic="/tf")
    for path in (bad, short, extra, topic):
        with pytest.raises(AssertionError):
            validate_mcap(path)


def test_the_fast_decoding_is_protobufs_json_mapping(tmp_path):
    """mcap_check.as_dict gives exactly what json_format.MessageToDict gives, on every message
    of a replay (scenes, transforms, joint states) and on one with NaN, an unset optional and
    a timestamp."""
    from google.protobuf import json_format
    from mcap.reader import make_reader

    from tests.mcap_check import _stored_class, as_dict

    path, *_ = scene(tmp_path, make("dlr2"))
    n = 0
    with open(path, "rb") as fh:
        for schema, _, message in make_reader(fh).iter_messages():
            msg = _stored_class(schema.name, schema.data).FromString(message.data)
            assert as_dict(msg) == json_format.MessageToDict(
                msg, preserving_proto_field_name=True, always_print_fields_with_no_presence=True)
            n += 1
    assert n == 12
    from foxglove_schemas_protobuf.JointStates_pb2 import JointStates

    js = JointStates()
    js.timestamp.seconds = 3
    j = js.joints.add(name="a", position=float("nan"), velocity=float("-inf"))
    assert not j.HasField("acceleration")
    assert as_dict(js) == json_format.MessageToDict(
        js, preserving_proto_field_name=True, always_print_fields_with_no_presence=True)
