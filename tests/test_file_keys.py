"""A file the config names (an object's mesh) is keyed by its contents, not only its name."""
from __future__ import annotations

import shutil

from pipeline import digest, schema
from pipeline.app import compose_config
from pipeline.paths import MESH_DIR
from pipeline.runner import prepare, stage_key


def _keys(tmp_path, mesh: str) -> dict[str, str]:
    cfg = compose_config(["task=sphere_translate", "object=mesh_sphere", f"object.mesh={mesh}",
                          f"paths.outputs={tmp_path / 'out'}"])
    container, dag, selected, _ = prepare(cfg)
    keys: dict[str, str] = {}
    for name in selected:
        stage = dag.stages[name]
        keys[name], _ = stage_key(stage, container, {n: keys[n] for n in stage.needs},
                                  tuple(container["cache"]["libraries"]))
    return keys


def test_an_edited_mesh_changes_the_keys_of_what_reads_it(tmp_path):
    mesh = tmp_path / "part.ply"
    shutil.copy(MESH_DIR / "sphere_r40mm.ply", mesh)
    before = _keys(tmp_path, str(mesh))
    assert before == _keys(tmp_path, str(mesh))  # the same file, the same keys
    text = mesh.read_bytes()
    mesh.write_bytes(text.replace(b"end_header", b"comment edited\nend_header", 1))
    after = _keys(tmp_path, str(mesh))
    assert after["motion"] != before["motion"]  # motion reads the object (its mass)
    assert all(after[n] != before[n] for n in before)  # and everything downstream


def test_file_digests_follow_nested_schema_fields(tmp_path):
    mesh = tmp_path / "m.ply"
    mesh.write_bytes(b"ply\n")
    got = digest.file_digests(schema.Config, {"object": {"mesh": str(mesh)}, "task": {}})
    assert got == {"object.mesh": digest.file_sha256(mesh)}
    assert digest.file_digests(schema.Config, {"object": {"mesh": None}}) == {}
    assert digest.file_digests(schema.Config, {"object": {"mesh": str(tmp_path / "no")}}) == {
        "object.mesh": "missing"}


def test_keys_without_files_are_unchanged(tmp_path):
    """A task whose object is analytic keys exactly as before (no ``files`` input)."""
    cfg = compose_config(["task=sphere_translate", f"paths.outputs={tmp_path}"])
    container, dag, _, _ = prepare(cfg)
    _, inputs = stage_key(dag.stages["motion"], container, {}, ())
    assert "files" not in inputs
