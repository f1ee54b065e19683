"""Malformed configs stop before any computation: one line naming the key, exit 2, nothing
written."""
from __future__ import annotations

import pickle
import subprocess
from pathlib import Path

import pytest

from tests.conftest import REPO, cli_batch, env_with, pipeline_args, run_pipeline_cli

pytestmark = pytest.mark.smoke

CASES = [
    (["task=nope"], "task"),
    (["object.mass=abc"], "object.mass"),
    (["object.mass=-1.0"], "object.mass"),
    (["task.mu=0.0"], "task.mu"),
    (["task.start.rpy_deg=null", "task.start.quat=[0,0,0,0]"], "task.start.quat"),
    (["object=mesh_sphere", "object.mesh=no_such_mesh.ply"], "object.mesh"),
    (["task.contacts=[[0.1,0,0]]"], "task.contacts[0]"),
    (["task.dt=nan"], "task.dt"),
    (["task.motion=[{type: spin, duration: 1.0}]"], "task.motion[0].type"),
    (["task=sphere_rotate", "object.radius=-0.01"], "object.radius"),
    (["task.motion=[{type: rotate, axis: [0,0,0], angle_deg: 90.0}]"], "task.motion[0].axis"),
    (["until=nowhere"], "until"),
    (["force=[nothing]"], "force[0]"),
    (["pipeline.stages.motion._target_=os.system"], "pipeline.stages.motion._target_"),
    (["task.mu=inf"], "task.mu"),
    (["task.motion=[{type: translate, duration: 1.0}]"], "task.motion[0].delta"),
    (["hand=karlsruhe", "hand.fingers.0.axes=[[0,0,0],[0,1,0],[0,1,0]]"], "hand"),
    (["hand.kind=robotic"], "hand.kind"),
    (["stage.synthesis.on_short=maybe"], "stage.synthesis.on_short"),
    (["stage.grasp_quality.cone=round"], "stage.grasp_quality.cone"),
    (["pipeline=fabricate", "stage.fabricate.safety_factor=0.5"],
     "stage.fabricate.safety_factor"),
    (["stage.fabricate.servos=[]"], "stage.fabricate.servos"),
    (["stage.fabricate.bearing.outer_diameter=-0.006"], "stage.fabricate.bearing.outer_diameter"),
    # stage and profile nodes have schemas: types, ranges, non-empty schedules
    (["profile.motion.dt_scale=-2"], "profile.motion.dt_scale"),
    (["profile.motion.dt_scale=0"], "profile.motion.dt_scale"),
    (["profile.motion.dt_scale=abc"], "profile.motion.dt_scale"),
    (["stage.floating.schedule=[]"], "stage.floating.schedule"),
    (["stage.floating.schedule.0.iterations=-5"], "stage.floating.schedule[0].iterations"),
    (["stage.floating.weights.task=heavy"], "stage.floating.weights.task"),
    (["stage.grasp_quality.edges=0"], "stage.grasp_quality.edges"),
    (["stage.grasp_quality.max_normal_force=-1"], "stage.grasp_quality.max_normal_force"),
    (["stage.synthesis.max_joints=0"], "stage.synthesis.max_joints"),
    (["stage.floating.weights.tassk=1.0"], "stage.floating.weights.tassk: unknown key; did "
                                          "you mean 'task'?"),
    # appended with +, a weight for no term composes; the stage check refuses it
    (["+stage.floating.weights.tassk=1.0"], "stage.floating.weights.tassk: unknown key; did "
                                           "you mean 'task'?"),
    # a rigid body's inertia; a finger for every hand contact
    (["object.inertia=[0,0,0]"], "object.inertia: must be positive definite"),
    (["object.inertia=[1,2,0,0,1,0,0,0,1]"], "object.inertia: a 3x3 inertia must be symmetric"),
    (["object.inertia=[1,0,0,0,1,0,0,0,-1]"], "object.inertia: must be positive definite"),
    (["object.inertia=[1,1,3]"], "object.inertia: principal moments must satisfy"),
    (["hand=dlr2", "hand.fingers=[]"], "hand.fingers"),
    (["hand=dlr2", "hand.fingers.0.tip_radius=-0.01"], "hand.fingers[0].tip_radius"),
    (["hand=dlr2", "hand.fingers.0.lengths=[0.0,0.075]"], "hand.fingers[0].lengths"),
    # a joint's speed and acceleration limits, and the fingertip's usable surface
    (["hand=dlr2", "hand.fingers.0.v_max=[6.0,-1.0,6.0]"], "hand.fingers[0].v_max[1]"),
    (["hand=dlr2", "hand.fingers.0.a_max=[200.0,200.0]"], "hand.fingers[0].a_max"),
    (["hand=karlsruhe", "hand.tip_surface=cube"], "hand.tip_surface"),
    (["stage.synthesis.v_max=0"], "stage.synthesis.v_max"),
    (["stage.whole_hand.substeps=-1"], "stage.whole_hand.substeps"),
    (["~stage.floating.solver"], "stage.floating.solver: required"),
    # unknown keys, with + too
    (["+colour=red"], "colour: unknown key"),
    (["+task.colour=red"], "task.colour: unknown key"),
    (["task.mmu=0.3"], "task.mmu: unknown key; did you mean 'mu'?"),
    (["task=vertcal_flip"], "task: allowed: ball_rotate"),
    # lines that keep the key
    (["+task.table={height: 0.0, mu: 0.0}"], "task.table.mu: must be > 0"),
    (["task.motion=[{type: hold, duration: 1.0}, {type: hold, duration: 1.0, speed: 2}]"],
     "task.motion[1].speed: unknown key"),
    (["pipeline.stages.motion._target_=stages.nosuch.run"], "pipeline.stages.motion._target_: "
                                                            "no module 'stages.nosuch'"),
    # sizes checked before anything runs
    (["task.dt=1e-7"], "task.dt: the motion (3.25 s at task.dt = 1e-07 s) has 32500001 frames"),
    (["task.motion.0.duration=1e5"], "task.dt: the motion (100000 s"),
    (["task.dt=1e9"], "task.dt: the time step"),
    # unknown keys appended with + or ++, at any depth, with the closest key
    (["+task.muu=0.5"], "task.muu: unknown key; did you mean 'mu'?"),
    (["++task.muu=0.5"], "task.muu: unknown key; did you mean 'mu'?"),
    (["+object.densty=500"], "object.densty: unknown key; did you mean 'density'?"),
    (["+profile.motion.dt_scal=1"], "profile.motion.dt_scal: unknown key; did you mean "
                                    "'dt_scale'?"),
    (["+stage.synthesis.weights.eeTarge=1"], "stage.synthesis.weights.eeTarge: unknown key; "
                                             "did you mean 'eeTarget'?"),
    (["+stage.synthesis.foo=1"], "stage.synthesis.foo: unknown key"),
    (["hand=dlr2", "+hand.fingers.0.bogus=1"], "hand.fingers[0].bogus: unknown key"),
    (["hand=dlr2", "+hand.fingers.0.tau_maxx=[1,1,1]"], "hand.fingers[0].tau_maxx: unknown "
                                                        "key; did you mean 'tau_max'?"),
    (["hand=human", "hand.digits.thum.base=[1,2]"], "hand.digits.thum: unknown key; did you "
                                                    "mean 'thumb'?"),
    # every kind of hand: positive torque, speed and acceleration limits
    (["stage.synthesis.tau_max=-1"], "stage.synthesis.tau_max: must be > 0"),
    (["stage.synthesis.a_max=-1"], "stage.synthesis.a_max: must be > 0"),
    (["hand=dlr2", "+hand.tau_max=-1"], "hand.tau_max: must be > 0"),
    (["hand=dlr2", "hand.fingers.0.tau_max=[-1,1.8,1.8]"], "hand.fingers[0].tau_max[0]: must "
                                                           "be > 0"),
    (["hand=karlsruhe", "hand.fingers.2.tau_max=[0.5,0.5,0]"], "hand.fingers[2].tau_max[2]: "
                                                               "must be > 0"),
    (["hand=human", "hand.tau_max=-1"], "hand.tau_max: must be > 0"),
    (["hand=human", "hand.v_max=0"], "hand.v_max: must be > 0"),
    (["hand=human", "hand.side=middle"], "hand.side: allowed: right, left"),
    (["pipeline=grasp", "grasp=nope"], "grasp: allowed: "),
    (["pipeline=grasp", "grasp.fingers=[thumb,pinky]"], "grasp.fingers[1]: unknown key; "
                                                        "allowed: index"),
    (["pipeline=grasp", "hand=designed"], "hand: a grasp is made by a reference hand"),
    (["pipeline=grasp", "hand=karlsruhe"], "grasp.fingers[0]: unknown key; allowed: finger1"),
    (["pipeline=grasp", "stage.grasp.mu=-1"], "stage.grasp.mu: must be > 0"),
    (["pipeline=grasp", "grasp.taxonomy.kind=grip"], "grasp.taxonomy.kind: allowed: power, "
                                                     "precision"),
    (["hand=dlr2", "+hand.side=left"], "hand.side: not used by"),
    (["hand=karlsruhe", "hand.fingers.1.a_max=[200,-1,200]"], "hand.fingers[1].a_max[1]"),
    (["hand=dlr2", "hand.fingers.0.link_radius=0"], "hand.fingers[0].link_radius: must be > 0"),
    (["hand=dlr2", "hand.density=-3"], "hand.density: must be > 0"),
    # a key the hand's kind does not use would change the cache key and nothing else
    (["+hand.tau_max=2"], "hand.tau_max: not used by a designed hand (kind: designed); it "
                          "comes from stage.synthesis.tau_max"),
    (["hand=dlr2", "+hand.tau_max=2"], "hand.tau_max: every finger sets its own"),
    (["hand=human", "+hand.fingers=[]"], "hand.fingers: not used by a D-H hand"),
    # joints: axes, couplings, one limit per coordinate, ranges
    (["hand=dlr2", "hand.fingers.0.axes=[[0,0,1],[0,1],[0,-1,0],[0,-1,0]]"],
     "hand.fingers[0].axes[1]: must be a list of 3 numbers"),
    (["hand=dlr2", "hand.fingers.0.axes=[[0,0,1],[0,0,0],[0,-1,0],[0,-1,0]]"],
     "hand.fingers[0].axes[1]: must be a nonzero vector"),
    (["hand=dlr2", "hand.fingers.0.source=[0,1,5,5]"], "hand.fingers[0].source: the joints' "
                                                       "coordinates must be numbered 0..2"),
    (["hand=dlr2", "hand.fingers.0.ratio=[1,1,1]"], "hand.fingers[0].ratio: one value per "
                                                    "joint (4)"),
    (["hand=dlr2", "hand.fingers.0.ratio=[1,1,0,1]"], "hand.fingers[0].ratio[2]: must be "
                                                      "nonzero"),
    (["hand=dlr2", "hand.fingers.0.q_min=[-37,-55,-20,-20]"],
     "hand.fingers[0].q_min: one value per joint coordinate (3)"),
    (["hand=dlr2", "hand.fingers.1.q_min=[40,-55,-20]"], "hand.fingers[1].q_max[0]: must be > "
                                                         "q_min[0] (40)"),
    (["hand=karlsruhe", "hand.fingers.0.limits_deg=false"],
     "hand.fingers[0].q_min[0]: must be within one turn"),
    (["hand=human", "hand.dh.q_min_deg=[70,-25,0,-10,-15]"], "hand.dh.q_max_deg[0]: must be > "
                                                             "q_min_deg[0] (70)"),
    # a key the hand's file does not give is added with +
    (["hand=dlr2", "hand.fingers.0.tip_surface=sphere"], "hand.fingers[0].tip_surface: unknown "
     "key in the composed config (+hand.fingers.0.tip_surface=... adds a key its schema"),
    # the stage that provides the hand runs for its kind
    (["hand=dlr2", "hand.stage=synthesis"], "hand.stage: the stage that provides a reference "
                                            "hand; allowed: motion, contacts, floating, reference_hand"),
    # misspelt options of every group
    (["hand=dlr"], "hand: allowed: designed, dlr2, human, karlsruhe; did you mean 'dlr2'?"),
    (["profile=cii"], "profile: allowed: ci, full; did you mean 'ci'?"),
    (["object=spher"], "object: allowed: ball, box"),
    (["stage=defalt"], "stage: allowed: default; did you mean 'default'?"),
    # the perturbation set and the refinement (pipeline=robust)
    (["robustness=wild"], "robustness: allowed: default, mild; did you mean 'mild'?"),
    (["robustness.friction=[1.2,0.6]"], "robustness.friction: a range [low, high] with low "
                                        "<= high"),
    (["robustness.torque_noise=-0.1"], "robustness.torque_noise: must be >= 0.0"),
    (["+robustness.spin=1"], "robustness.spin: unknown key; allowed: friction"),
    (["pipeline=robust",
      "stage.refine.parameters=[{path: track.nope, low: 1.0, high: 2.0}]"],
     "stage.refine.parameters[0].path: a number under stage.simulate"),
    (["pipeline=robust",
      "stage.refine.parameters=[{path: track.squeeze, low: 0.1, high: 1.0}]"],
     "stage.refine.parameters[0].path: a number under stage.simulate (such as "
     "track.damping_ratio); that setting is not a number"),
    (["pipeline=robust",
      "stage.refine.parameters=[{path: track.damping_ratio, low: 2.0, high: 1.0}]"],
     "stage.refine.parameters[0].high: must be > low (2.0)"),
    (["pipeline=robust",
      "stage.refine.parameters=[{path: track.damping_ratio, low: 0.0, high: 1.0, log: true}]"],
     "stage.refine.parameters[0].low: must be > 0 on a log scale"),
    (["profile.refine.popsize=1"], "profile.refine.popsize: must be >= 2"),
    (["pipeline=robust", "stage.refine.hand.link_length=0.05"],
     "stage.refine.hand.link_length: must be <= 0.01"),
    (["pipeline=robust", "stage.refine.hand.axis_deg=-1"],
     "stage.refine.hand.axis_deg: must be >= 0.0"),
    (["pipeline=robust", "+stage.refine.hand.joints=1"],
     "stage.refine.hand.joints: unknown key; allowed:"),
    (["pipeline=robust", "stage.simulate.controller=object_impedance"],
     "stage.refine.parameters: settings the controller stage.simulate.controller="
     "object_impedance uses (every one given is under track.)"),
    (["dask.workers=0"], "dask.workers: must be >= 1"),
    # automatic initial contacts
    (["task.contacts=automatic"], "task.contacts: a list of points [x, y, z] on the object's "
                                  "surface (object frame, m), or auto"),
    (["task.contacts=auto"], "task.n_contacts: required with task.contacts: auto"),
    (["task.contacts=auto", "task.n_contacts=1"], "task.n_contacts: must be >= 2"),
    (["task.n_contacts=3"], "task.n_contacts: only with task.contacts: auto"),
    (["stage.contacts.approach_deg=0"], "stage.contacts.approach_deg: must be > 0"),
    (["profile.contacts.starts=0"], "profile.contacts.starts: must be >= 1"),
    # the palm's placement: a pose, or auto (a reference hand is placed by the task)
    (["task.base=below"], "task.base: {pos: [x, y, z], rpy_deg: [roll, pitch, yaw], radius: r}"),
    (["task.base={pos: [0,0,0], rpy_deg: [0,0,0], radius: -0.05}"], "task.base.radius: must be "
                                                                    "> 0"),
    (["hand=dlr2", "task.base=auto"], "task.base: a reference hand is placed by the task"),
    # paths
    (["task.name=x/../../../../escaped"], "task.name"),
    (["task.name=" + "a" * 300], "task.name"),
    (["paths.outputs="], "paths.outputs"),
]


@pytest.fixture(scope="module")
def cli(tmp_path_factory: pytest.TempPathFactory):
    """Every single-run and multirun case of this module through the command line's entry
    point, in one interpreter (each with an outputs folder of its own): ``cli(i, kind)`` is
    case ``i``'s result and that folder."""
    root = tmp_path_factory.mktemp("cli")
    runs = [(("case", i), [f"paths.outputs={root / f'case{i}'}", *ov])
            for i, (ov, _) in enumerate(CASES)]
    runs += [(("option", i), [f"paths.outputs={root / f'option{i}'}", ov])
             for i, (ov, _) in enumerate(OPTIONS)]
    runs += [(("multirun", i), ["-m", f"paths.outputs={root / f'multirun{i}'}", *ov,
                                "until=motion"])
             for i, (ov, _) in enumerate(MULTIRUN_CASES)]
    results = cli_batch([args for _, args in runs], root / "batch")
    by_case = {case: res for (case, _), res in zip(runs, results)}
    return lambda kind, i: (by_case[(kind, i)], root / f"{kind}{i}")


@pytest.mark.parametrize("i", range(len(CASES)), ids=[c[1] + ":" + c[0][-1] for c in CASES])
def test_bad_input_exits_2_with_one_line(cli, i):
    key = CASES[i][1]
    res, outputs = cli("case", i)
    assert res.returncode == 2, (res.stdout, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith(f"config error: {key}"), lines[0]
    assert "Traceback" not in res.stderr and res.stdout == ""
    assert not outputs.exists()  # no cache, no run directory


def test_the_batched_entry_point_is_the_command_line(tmp_path):
    """The batch runs exactly what ``python -m pipeline`` runs: a few cases through a process
    of their own give the same exit code and lines."""
    for i in (0, 30, len(CASES) - 1):
        own = run_pipeline_cli(tmp_path / f"own{i}", *CASES[i][0], fixture=False)
        (batched,) = cli_batch([[f"paths.outputs={tmp_path / f'batch{i}'}", *CASES[i][0]]],
                               tmp_path / f"b{i}")
        assert (own.returncode, own.stdout) == (batched.returncode, batched.stdout)
        assert own.stderr.replace(f"own{i}", "X") == batched.stderr.replace(f"batch{i}", "X")


#: a misspelt option names the closest one, wherever it comes in the line
OPTIONS = [("task=vertcal_flip", "vertical_flip"), ("object=spher", "sphere"),
           ("task=sphere_translat", "sphere_translate")]


@pytest.mark.parametrize("i", range(len(OPTIONS)), ids=[o[0] for o in OPTIONS])
def test_a_misspelt_option_names_the_closest(cli, i):
    override, close = OPTIONS[i]
    res, outputs = cli("option", i)
    assert res.returncode == 2, (res.stdout, res.stderr)
    (line,) = res.stderr.strip().splitlines()
    assert line.endswith(f"; did you mean {close!r}? (got {override.split('=')[1]!r})"), line
    assert not outputs.exists()


#: mesh files that are not there, not a mesh, or not a closed surface
MESH_FILES = {"missing.ply": None, "garbage.ply": "not a mesh\n", "empty.obj": "",
              "open.obj": "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nf 1 2 3\n"}


@pytest.mark.parametrize("name", MESH_FILES)
def test_a_bad_mesh_file_says_what_a_mesh_must_be(tmp_path, name):
    path = tmp_path / name
    if MESH_FILES[name] is not None:
        path.write_text(MESH_FILES[name])
    outputs = tmp_path / "outputs"
    res = run_pipeline_cli(outputs, "object=mesh_sphere", f"object.mesh={path}", fixture=False)
    assert res.returncode == 2, (res.stdout, res.stderr)
    assert res.stdout == ""  # the mesh reader's own complaints are not let through
    (line,) = res.stderr.strip().splitlines()
    assert line.startswith("config error: object.mesh: "), line
    assert "in metres (times object.mesh_scale)" in line, line
    assert "re-centred on its centroid" in line, line
    assert not outputs.exists()


def test_contacts_off_a_mesh_say_where_its_centroid_is_in_the_file(tmp_path):
    """Contacts written in the mesh file's coordinates miss the re-centred object frame."""
    corners = [(x, y, z) for x in (0.08, 0.12) for y in (-0.02, 0.02) for z in (-0.02, 0.02)]
    faces = [(1, 3, 4, 2), (5, 6, 8, 7), (1, 2, 6, 5), (3, 7, 8, 4), (1, 5, 7, 3), (2, 4, 8, 6)]
    obj = "".join(f"v {x} {y} {z}\n" for x, y, z in corners) + "".join(
        f"f {a} {b} {c}\nf {a} {c} {d}\n" for a, b, c, d in faces)
    (tmp_path / "box.obj").write_text(obj)
    outputs = tmp_path / "outputs"
    res = run_pipeline_cli(outputs, "task=sphere_translate", "object=mesh_sphere",
                           f"object.mesh={tmp_path / 'box.obj'}",
                           "task.contacts=[[0.12,0,0],[0.08,0,0]]", fixture=False)
    assert res.returncode == 2, (res.stdout, res.stderr)
    (line,) = res.stderr.strip().splitlines()
    assert line.startswith("config error: task.contacts[0]: must lie on the mesh surface"), line
    assert "re-centred on its centroid, at (0.1, 0, 0) m in the file" in line, line
    assert "it is 100.00 mm outside" in line, line
    assert not outputs.exists()


#: task files with a bad type, an unknown key, and a YAML syntax error
TASK_FILES = {
    "bad_types": "task:\n  name: bad_types\n  dt: fast\n",
    "bad_key": "task:\n  name: bad_key\n  mu_table: 0.3\n",
    "bad_yaml": "task:\n  name: bad_yaml\n  motion: [{type: hold, duration: 1.0}\n"
                "  contacts: [[0.05, 0, 0]]\n",
}
FILE_CASES = [
    ("bad_types", "config error: task.dt: must be a number (got 'fast') (in task/bad_types)"),
    ("bad_key", "config error: task.mu_table: unknown key; did you mean 'table'? "
                "(in task/bad_key)"),
    ("bad_yaml", "config error: {dir}/task/bad_yaml.yaml, line 8, column 3: YAML syntax"),
]


@pytest.mark.parametrize("name,line", FILE_CASES, ids=[c[0] for c in FILE_CASES])
def test_errors_in_a_task_file_name_the_key_and_the_file(tmp_path, name, line):
    conf = tmp_path / "conf"
    (conf / "task").mkdir(parents=True)
    header = "# @package _global_\ndefaults:\n  - /task/vertical_flip\n  - _self_\n"
    (conf / "task" / f"{name}.yaml").write_text(header + TASK_FILES[name])
    outputs = tmp_path / "outputs"
    res = run_pipeline_cli(outputs, f"hydra.searchpath=[file://{conf}]", f"task={name}",
                           fixture=False)
    assert res.returncode == 2, (res.stdout, res.stderr)
    (got,) = res.stderr.strip().splitlines()
    assert got.startswith(line.format(dir=conf)), got
    assert not outputs.exists()


#: a user's hand files: a negative torque limit, a misspelt key
HAND_FILES = {
    "neg_tau": ("fingers:\n  - {base_pos: [0, 0.05, 0], axes: [[0, 0, 1], [0, 1, 0]], "
                "lengths: [0.05, 0.04], tau_max: [-1.0, 1.0]}\n",
                "config error: hand.fingers[0].tau_max[0]: must be > 0.0 (got -1.0)"),
    "bad_key": ("fingers:\n  - {base_pos: [0, 0.05, 0], axes: [[0, 0, 1], [0, 1, 0]], "
                "lengths: [0.05, 0.04], tau_maxx: [1.0, 1.0]}\n",
                "config error: hand.fingers[0].tau_maxx: unknown key; did you mean "
                "'tau_max'?"),
}


@pytest.mark.parametrize("name", HAND_FILES)
def test_errors_in_a_hand_file_name_the_key(tmp_path, name):
    conf = tmp_path / "conf"
    (conf / "hand").mkdir(parents=True)
    body, line = HAND_FILES[name]
    (conf / "hand" / f"{name}.yaml").write_text(
        f"name: {name}\nkind: reference\nstage: reference_hand\n" + body)
    outputs = tmp_path / "outputs"
    res = subprocess.run(pipeline_args(outputs, f"hand={name}", fixture=False,
                                       flags=("--config-dir", str(conf))),
                         cwd=REPO, env=env_with(), capture_output=True, text=True, timeout=300)
    assert res.returncode == 2, (res.stdout, res.stderr)
    (got,) = res.stderr.strip().splitlines()
    assert got.startswith(line), got
    assert not outputs.exists()


MULTIRUN_CASES = [
    (["task.mu=0.8,-1"], {1: "task.mu: must be > 0"}),
    (["task=vertical_flip,nope"], {1: "task: allowed: ball_rotate"}),
    (["task.dt=abc,0.05"], {0: "task.dt: must be a number (got 'abc')"}),
    (["task.mu=0.8,0.9", "stage.grasp_quality.edges=2,8"],
     {0: "stage.grasp_quality.edges", 2: "stage.grasp_quality.edges"}),
    (["task.mu=0.8,0.9", "+task.muu=0.5"], {0: "task.muu: unknown key; did you mean 'mu'?",
                                            1: "task.muu: unknown key; did you mean 'mu'?"}),
    (["++task.muu=0.5"], {0: "task.muu: unknown key; did you mean 'mu'?"}),
    (["hand=dlr2,karlsruhe", "hand.fingers.0.tau_max=[-1,1,1]"],
     {0: "hand.fingers[0].tau_max[0]: must be > 0", 1: "hand.fingers[0].tau_max[0]"}),
]


@pytest.mark.parametrize("i", range(len(MULTIRUN_CASES)),
                         ids=[c[0][0] for c in MULTIRUN_CASES])
def test_a_multirun_with_bad_jobs_launches_none(cli, i):
    bad = MULTIRUN_CASES[i][1]
    res, outputs = cli("multirun", i)
    assert res.returncode == 2, (res.stdout, res.stderr)
    lines = res.stderr.strip().splitlines()
    assert "Traceback" not in res.stderr
    assert len(lines) == len(bad) + 1, lines  # one line per bad job, then the count
    for line, (job, key) in zip(lines, sorted(bad.items())):
        assert line.startswith(f"job #{job} (") and f": config error: {key}" in line, line
    assert lines[-1].endswith("none was launched")
    assert not outputs.exists()


def test_a_multirun_refuses_a_misspelt_key_in_a_users_task_file(tmp_path):
    conf = tmp_path / "conf"
    (conf / "task").mkdir(parents=True)
    (conf / "task" / "mine.yaml").write_text(
        "# @package _global_\ndefaults:\n  - /task/sphere_translate\n  - _self_\n"
        "task:\n  name: mine\n  muu: 0.5\n")
    outputs = tmp_path / "outputs"
    res = subprocess.run(pipeline_args(outputs, "task=mine,sphere_translate", "until=motion",
                                       fixture=False, flags=("-m", "--config-dir", str(conf))),
                         cwd=REPO, env=env_with(), capture_output=True, text=True, timeout=300)
    assert res.returncode == 2, (res.stdout, res.stderr)
    first, last = res.stderr.strip().splitlines()
    assert first.startswith("job #0 (") and first.endswith(
        ": config error: task.muu: unknown key; did you mean 'mu'? (in task/mine)"), first
    assert last == "1 of 2 jobs are invalid; none was launched"
    assert not outputs.exists()


def test_errors_survive_pickling_to_and_from_dask_workers():
    from pipeline.errors import ConfigError, OutputError, StageFailed

    err = pickle.loads(pickle.dumps(ConfigError("task.mu", "must be > 0", -1.0)))
    assert err.line() == "config error: task.mu: must be > 0 (got -1.0)"
    out = pickle.loads(pickle.dumps(OutputError("/x", "no space left on device")))
    assert out.line() == "output error: /x: no space left on device"
    failed = pickle.loads(pickle.dumps(StageFailed("did not converge", {"cost": 1.0})))
    assert failed.reason == "did not converge" and failed.metrics == {"cost": 1.0}


def test_every_catalogue_task_passes_the_new_checks():
    """The schemas refuse nothing the catalogue uses, on every hand that has enough fingers."""
    from pipeline.app import compose_config
    from pipeline.regress import catalogue
    from pipeline.runner import prepare

    for task in catalogue():
        prepare(compose_config([f"task={task}", "profile=ci"]))
    for hand in ("karlsruhe", "dlr2", "human"):
        prepare(compose_config(["task=vertical_flip", f"hand={hand}"]))
