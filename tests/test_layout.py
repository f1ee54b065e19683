"""The layout of ``stages`` (DESIGN 3): a stage imports shared code, never another stage; a
stage's ``__init__`` only re-exports the ``run`` of its ``stage`` module; a stage's code digest
covers the shared code it imports."""
from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from pipeline import digest

STAGES_DIR = Path(__file__).resolve().parent.parent / "stages"
PIPELINE_CONF = STAGES_DIR.parent / "conf" / "pipeline"
#: a stage package is one with a ``stage`` module
STAGES = sorted(p.parent.name for p in STAGES_DIR.glob("*/stage.py"))


def _imported(path: Path) -> set[str]:
    """The ``stages.*`` modules a file imports (absolute imports: the project uses no
    relative ones), including imports inside functions."""
    tree = ast.parse(path.read_text(), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"{path}: relative import"
            names.add(node.module or "")
    return {n for n in names if n.startswith("stages.")}


def test_the_dag_runs_every_stage_package_and_only_them():
    targets = set()
    for conf in PIPELINE_CONF.glob("*.yaml"):
        for node in (OmegaConf.load(conf).get("stages") or {}).values():
            if "_target_" in node:  # a file on top of another may only switch stages
                targets.add(str(node["_target_"]))
    assert {t.split(".")[1] for t in targets} == set(STAGES)
    assert targets == {f"stages.{s}.run" for s in STAGES}


def test_a_stage_imports_shared_code_never_another_stage():
    bad = []
    for path in sorted(STAGES_DIR.rglob("*.py")):
        rel = path.relative_to(STAGES_DIR)
        owner = rel.parts[0] if len(rel.parts) > 1 and rel.parts[0] in STAGES else None
        for name in _imported(path):
            pkg = name.split(".")[1]
            if pkg in STAGES and pkg != owner:
                bad.append(f"stages/{rel} imports {name}")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("stage", STAGES)
def test_a_stage_init_only_re_exports_its_run(stage):
    tree = ast.parse((STAGES_DIR / stage / "__init__.py").read_text())
    body = [n for n in tree.body
            if not (isinstance(n, ast.Expr) and isinstance(n.value, ast.Constant))]
    imports = [n for n in body if isinstance(n, ast.ImportFrom)]
    rest = [n for n in body if not isinstance(n, ast.ImportFrom)]
    assert [(n.module, [a.name for a in n.names]) for n in imports] == [
        (f"stages.{stage}.stage", ["run"])]
    assert all(isinstance(n, ast.Assign) and n.targets[0].id == "__all__" for n in rest)
    package = importlib.import_module(f"stages.{stage}")
    assert package.run is importlib.import_module(f"stages.{stage}.stage").run


def _files(module: str) -> set[str]:
    return {str(p.relative_to(STAGES_DIR.parent)) for p in digest.code_files(module)}


def test_the_code_digest_covers_the_shared_code_a_stage_imports():
    contact = {f"stages/lib/floating_model/{m}.py" for m in ("problem", "terms", "build", "postprocess",
                                                   "validity")}
    assert contact <= _files("stages.floating")
    assert contact <= _files("stages.whole_hand")
    assert "stages/lib/floating_model/names.py" in _files("stages.floating")  # the physics terms
    assert "stages/lib/hands/assign.py" in _files("stages.reference_hand")
    assert "stages/lib/hands/assign.py" not in _files("stages.synthesis")
    assert not any(f.startswith("stages/lib/floating_model/") for f in _files("stages.synthesis"))
    for stage in STAGES:
        others = {f for f in _files(f"stages.{stage}")
                  if f.split("/")[1] in STAGES and f.split("/")[1] != stage}
        assert not others, f"{stage}'s digest covers another stage: {sorted(others)}"


def _module_graph(package: Path) -> dict[str, set[str]]:
    """Which of the package's modules each of its modules imports (at the top or inside a
    function), a package's ``__init__`` standing for the package."""
    top = package.name
    mods = {".".join((top, *p.relative_to(package).with_suffix("").parts))
            .removesuffix(".__init__"): p for p in package.rglob("*.py")}
    graph = {}
    for name, path in mods.items():
        deps: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module \
                    and node.module.split(".")[0] == top:
                deps.add(node.module)
                deps.update(f"{node.module}.{a.name}" for a in node.names)
            elif isinstance(node, ast.Import):
                deps.update(a.name for a in node.names if a.name.split(".")[0] == top)
        # a package's own modules are not a circle with its __init__
        graph[name] = {d for d in deps if d in mods and d != name and d != top
                       and not d.startswith(name + ".")}
    return graph


def test_the_engine_has_no_import_circle():
    from graphlib import CycleError, TopologicalSorter

    graph = _module_graph(STAGES_DIR.parent / "pipeline")
    try:
        list(TopologicalSorter(graph).static_order())
    except CycleError as exc:
        pytest.fail(f"pipeline/ imports in a circle: {' -> '.join(exc.args[1])}")


def test_the_simulation_and_the_hand_models_do_not_import_the_visualisation():
    """Shared geometry (a shape's surface mesh) is in stages/lib/geometry, so that the scene
    MuJoCo simulates and the hands' collision models need no plotting or replay code."""
    lib = STAGES_DIR / "lib"
    paths = [p for package in ("physics", "geometry", "floating_model")
             for p in (lib / package).rglob("*.py")]
    paths += [lib / "hands" / f for f in ("collision.py", "capsules.py", "kinematics.py",
                                          "morphology.py")]
    for path in paths:
        assert not any(n.startswith("stages.lib.viz") for n in _imported(path)), path


def test_the_tree_tells_the_stages_from_the_shared_models():
    """Every folder of stages/ is a DAG stage (it has a stage module) but one: lib/, the
    shared models (DESIGN 3)."""
    folders = {p.name for p in STAGES_DIR.iterdir() if p.is_dir() and p.name != "__pycache__"}
    assert folders == set(STAGES) | {"lib"}
    assert not any((STAGES_DIR / "lib").glob("*/stage.py"))
    targets = OmegaConf.to_container(OmegaConf.load(PIPELINE_CONF / "default.yaml"))
    for name, spec in targets["stages"].items():
        assert spec["_target_"].split(".")[1] in STAGES, (name, spec["_target_"])
