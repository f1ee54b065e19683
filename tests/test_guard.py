"""Config files are data: none may set hydra.* (callbacks, launcher, logging) or a _target_,
and no override may name a callable or a callback, so a shared task file cannot run code or
write files when someone runs it."""
from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from tests.conftest import REPO, env_with, pipeline_args

HEADER = "defaults:\n  - /task/vertical_flip\n  - _self_\n"
#: a task file that writes a file through Hydra's callbacks, as a shared file might
CALLBACK = ("# @package _global_\n" + HEADER +
            "hydra:\n  callbacks:\n    w:\n      _target_: numpy.savetxt\n"
            "      fname: {mark}\n      X: [1.0, 2.0]\n")
COPY = ("# @package _global_\n" + HEADER +
        "hydra:\n  callbacks:\n    w:\n      _target_: shutil.copyfile\n"
        "      src: {src}\n      dst: {mark}\n")
LOGGING = ("# @package _global_\n" + HEADER +
           "hydra:\n  job_logging:\n    handlers:\n      f:\n        class: "
           "logging.FileHandler\n        filename: {mark}\n")
LAUNCHER = "# @package _global_\ndefaults:\n  - /task/vertical_flip\n" \
           "  - override /hydra/launcher: basic\n  - _self_\n"
TARGET = "# @package _global_\n" + HEADER + "task:\n  start: {{_target_: shutil.copyfile}}\n"
OBJECT = "# @package _global_\n" + HEADER + "object:\n  _target_: builtins.print\n"

FILES = {
    "callback": (CALLBACK, "task/callback: hydra: a config file may not set hydra.*"),
    "copy": (COPY, "task/copy: hydra: a config file may not set hydra.*"),
    "logging": (LOGGING, "task/logging: hydra: a config file may not set hydra.*"),
    "launcher": (LAUNCHER, "task/launcher: defaults: /hydra/launcher: a config file may not"),
    "target": (TARGET, "task/target: task.start._target_: a config file may not set a "
                       "_target_"),
    "object_target": (OBJECT, "task/object_target: object._target_: a config file may not"),
}


def _run(outputs: Path, conf: Path, *args: str, multirun: bool) -> subprocess.CompletedProcess:
    return subprocess.run(
        pipeline_args(outputs, f"hydra.searchpath=[file://{conf}]", *args, "until=motion",
                      fixture=False, flags=("-m",) if multirun else ()),
        cwd=REPO, env=env_with(), capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("multirun", [False, True], ids=["run", "multirun"])
@pytest.mark.parametrize("name", sorted(FILES))
def test_a_task_file_cannot_set_hydra_or_a_target(tmp_path, name, multirun):
    conf, mark, outputs = tmp_path / "conf", tmp_path / "written.txt", tmp_path / "outputs"
    (conf / "task").mkdir(parents=True)
    src = tmp_path / "src.txt"
    src.write_text("secret\n")
    text, line = FILES[name]
    (conf / "task" / f"{name}.yaml").write_text(text.format(mark=mark, src=src))
    res = _run(outputs, conf, f"task={name}", multirun=multirun)
    assert res.returncode == 2, (res.stdout, res.stderr)
    assert "Traceback" not in res.stderr
    assert line in res.stderr.strip().splitlines()[0], res.stderr
    assert not mark.exists() and not outputs.exists()


@pytest.mark.parametrize("override,key", [
    ("hydra.callbacks.w._target_=numpy.savetxt", "hydra.callbacks.w._target_"),
    ("+hydra.callbacks.w={_target_: numpy.savetxt, fname: x, X: [1]}", "hydra.callbacks.w"),
    ("task.start={_target_: os.system}", "task.start._target_"),
    ("+object._target_=builtins.print", "object._target_"),
    # the Optuna sweeper instantiates this dotted path
    ("hydra.sweeper.custom_search_space=os.system", "hydra.sweeper.custom_search_space"),
])
def test_an_override_cannot_name_a_callable_or_a_callback(tmp_path, override, key):
    outputs = tmp_path / "outputs"
    for flags in ((), ("-m",)):
        res = subprocess.run(pipeline_args(outputs, override, "until=motion", fixture=False,
                                           flags=flags),
                             cwd=REPO, env=env_with(), capture_output=True, text=True,
                             timeout=300)
        assert res.returncode == 2, (flags, res.stdout, res.stderr)
        assert f"config error: {key}: " in res.stderr.strip().splitlines()[0], res.stderr
        assert "Traceback" not in res.stderr and not outputs.exists()


def test_checks_see_exactly_the_files_hydra_would_merge(tmp_path):
    """The project's own files (its primary config, the DAG's stage callables) pass; the
    same content in a task file does not."""
    from hydra import initialize_config_dir

    from pipeline import guard
    from pipeline.errors import ConfigError
    from pipeline.paths import CONF_DIR

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        guard.check_sources("config", ["task=egg_rotate", "hand=karlsruhe"])
        guard.check_sources("config", ["pipeline=floating_grasp"])
    conf = tmp_path / "conf"
    (conf / "task").mkdir(parents=True)
    (conf / "task" / "dag.yaml").write_text(
        "# @package _global_\n" + HEADER + "pipeline:\n  stages:\n    motion:\n"
        "      _target_: stages.motion.run\n" + "hydra:\n  run:\n    dir: /tmp\n")
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        with pytest.raises(ConfigError, match="task/dag: hydra"):
            guard.check_sources("config", [f"hydra.searchpath=[file://{conf}]", "task=dag"])
