"""Structured-config schemas, registered in Hydra's ConfigStore.

OmegaConf checks the types when the config is composed; the checks beyond types (ranges,
lengths, allowed values, unit quaternions, existing files) are declared here as field metadata
and enforced by :mod:`pipeline.validate`, so that the rule and the field stay side by side.

Metadata keys: ``gt``/``ge``/``lt``/``le`` (numbers), ``length`` (lists), ``min_items``,
``choices``, ``pattern`` (strings, with ``pattern_says`` as the message), ``unit_quat``,
``nonzero`` (vector), ``numbers`` (a list of numbers), ``file`` (must exist, with
``file_says`` saying what it must be), ``items`` (checks applied to each element of a list),
``values`` (to each value of a mapping), ``schema`` (an optional node typed Any for
composition, checked against this dataclass). Every
float anywhere in the config must be finite, and no node may carry a key its schema does not
declare.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional

from omegaconf import MISSING

SHAPES = ("sphere", "box", "cylinder", "capsule", "ellipsoid", "egg", "mesh")
SEGMENT_TYPES = ("translate", "rotate", "circle", "hemisphere", "hold", "ee_path")
#: fields each segment type needs (checked by pipeline.validate)
SEGMENT_REQUIRED = {
    "translate": ("delta",),
    "rotate": ("axis", "angle_deg"),
    "circle": ("normal", "radius"),
    "hemisphere": ("normal", "radius"),
    "hold": (),
    "ee_path": ("points",),
}
#: fields each shape needs
SHAPE_REQUIRED = {
    "sphere": ("radius",),
    "box": ("half_extents",),
    "cylinder": ("radius", "half_height"),
    "capsule": ("radius", "half_height"),
    "ellipsoid": ("semi_axes",),
    "egg": ("radius", "top_semi_axis"),
    "mesh": ("mesh",),
}


#: what an object's mesh file must be, said with every error about one
MESH_SAYS = ("a closed PLY, OBJ or STL triangle mesh in metres (times object.mesh_scale), "
             "re-centred on its centroid (the object frame's origin)")

#: a name that becomes part of a path: no separators, no "..", not too long
NAME_PATTERN = r"(?!\.\.?$)[A-Za-z0-9_.-]{1,64}"
NAME_SAYS = "1-64 characters of A-Z a-z 0-9 _ . - (it names the run directory)"


def spec(default: Any = MISSING, **checks: Any) -> Any:
    """A dataclass field with validation metadata."""
    if isinstance(default, (list, dict)):
        value = default
        return field(default_factory=lambda: type(value)(value), metadata=checks)
    return field(default=default, metadata=checks)


@dataclass
class PoseConfig:
    pos: List[float] = spec([0.0, 0.0, 0.0], length=3)
    #: scalar-last (x, y, z, w); give either quat or rpy_deg
    quat: Optional[List[float]] = spec(None, length=4, unit_quat=True)
    rpy_deg: Optional[List[float]] = spec(None, length=3)


@dataclass
class TableConfig:
    #: height of the table plane (world z, m); its normal is +z
    height: float = spec()
    mu: float = spec(gt=0)


@dataclass
class BaseConfig:
    """Placement of the hand's palm frame (``base``) in the world, and the palm disc radius."""

    pos: List[float] = spec([0.0, 0.0, 0.0], length=3)
    rpy_deg: List[float] = spec([0.0, 0.0, 0.0], length=3)
    radius: float = spec(0.05, gt=0)


@dataclass
class SegmentConfig:
    type: str = spec(MISSING, choices=SEGMENT_TYPES)
    duration: float = spec(1.0, gt=0)
    #: time profile of the segment: smooth (quintic, zero velocity and acceleration at the ends)
    profile: str = spec("smooth", choices=("smooth", "linear"))
    #: the commanded pose on every frame of the segment (default), or (false) only at its
    #: end, leaving the way there to the plan
    track: Optional[bool] = None
    # translate
    delta: Optional[List[float]] = spec(None, length=3)
    # rotate
    axis: Optional[List[float]] = spec(None, length=3, nonzero=True)
    angle_deg: Optional[float] = None
    #: a point on the rotation axis (world); None: the object's centre at the segment start
    point: Optional[List[float]] = spec(None, length=3)
    # circle / hemisphere
    normal: Optional[List[float]] = spec(None, length=3, nonzero=True)
    radius: Optional[float] = spec(None, gt=0)
    turns: float = spec(1.0, gt=0)
    #: circle: direction from the centre to the start point (projected into the plane)
    start_dir: Optional[List[float]] = spec(None, length=3, nonzero=True)
    #: hemisphere: azimuth swept while going down and back up
    sweep_deg: float = 180.0
    #: hemisphere: lowest elevation reached (90 is the pole)
    min_elevation_deg: float = spec(30.0, ge=0)
    # ee_path: waypoints (world) that the task's ce_point follows, after its current position
    points: Optional[List[Any]] = spec(None, min_items=1, items={"length": 3, "numbers": True})


CONTACTS_SAYS = ("a list of points [x, y, z] on the object's surface (object frame, m), or "
                 "auto (the contacts stage chooses task.n_contacts of them)")


BASE_SAYS = ("{pos: [x, y, z], rpy_deg: [roll, pitch, yaw], radius: r} (world, m, deg), or "
             "auto (the contacts stage places the palm facing the object)")


@dataclass
class TaskConfig:
    #: names the run directory, so it is a plain file name
    name: str = spec(MISSING, pattern=NAME_PATTERN, pattern_says=NAME_SAYS)
    description: str = ""
    #: time step of the plan (s)
    dt: float = spec(0.05, gt=0)
    gravity: bool = True
    #: hand-object Coulomb friction
    mu: float = spec(0.8, gt=0)
    #: typed Any for composition (OmegaConf cannot merge an override such as
    #: ``+task.table={height: 0.0, mu: 0.5}`` into a None structured node), checked
    #: against TableConfig by pipeline.validate
    table: Any = spec(None, schema=TableConfig)
    start: PoseConfig = field(default_factory=PoseConfig)
    motion: List[SegmentConfig] = spec([], min_items=1)
    #: initial finger contacts, object frame (m); each must lie on the surface. Or ``auto``:
    #: the contacts stage chooses ``n_contacts`` of them (typed Any for that word)
    contacts: Any = spec([], min_items=1, items={"length": 3, "numbers": True},
                         word="auto", word_says=CONTACTS_SAYS)
    #: how many contacts ``contacts: auto`` chooses
    n_contacts: Optional[int] = spec(None, ge=2, le=8)
    #: object points touching the environment (table, pen tip on paper), object frame
    environment_contacts: List[Any] = spec([], items={"length": 3, "numbers": True})
    #: a point fixed on the object that ee_path segments steer (drawing tasks), object frame
    ce_point: Optional[List[float]] = spec(None, length=3)
    #: the hand's palm placement, or ``auto`` (the default): the contacts stage places it
    #: facing the object (stages/lib/grasp_analysis/placement.py); typed Any for that word
    base: Any = spec("auto", schema=BaseConfig, word="auto", word_says=BASE_SAYS)


@dataclass
class ObjectConfig:
    name: str = MISSING
    shape: str = spec(MISSING, choices=SHAPES)
    radius: Optional[float] = spec(None, gt=0)
    half_extents: Optional[List[float]] = spec(None, length=3, items={"gt": 0})
    half_height: Optional[float] = spec(None, gt=0)
    semi_axes: Optional[List[float]] = spec(None, length=3, items={"gt": 0})
    #: egg: semi-axis of the ellipsoidal top half (the bottom half is a hemisphere of radius)
    top_semi_axis: Optional[float] = spec(None, gt=0)
    #: mesh file (PLY/OBJ/STL, metres after mesh_scale), relative to the working directory
    #: or to conf/object/meshes; the object frame's origin is the mesh's centroid
    mesh: Optional[str] = spec(None, file=True, file_says=MESH_SAYS)
    mesh_scale: float = spec(1.0, gt=0)
    density: float = spec(500.0, gt=0)
    #: overrides the mass from density (the inertia is scaled with it)
    mass: Optional[float] = spec(None, gt=0)
    #: principal moments [Ixx, Iyy, Izz] or a full 3x3 row-major list (object frame, kg m^2)
    inertia: Optional[List[float]] = spec(None, numbers=True)


@dataclass
class StageSpec:
    #: callable ``run(ctx) -> metrics``; must resolve inside an allowed package
    _target_: str = MISSING
    needs: List[str] = field(default_factory=list)
    #: stages whose entries the stage reads where they have one, and runs after: it runs
    #: without them where they failed (their keys, or their absence, enter its key)
    uses: List[str] = field(default_factory=list)
    #: config nodes (dotted paths) the stage reads: exactly these enter its cache key
    reads: List[str] = field(default_factory=list)
    #: metrics shown on the stage's line
    summary: List[str] = field(default_factory=list)
    #: false leaves the stage out of the graph (an interpolation such as
    #: ``${eq:${hand.kind},designed}`` lets another config group choose)
    enabled: bool = True


@dataclass
class PipelineConfig:
    stages: Dict[str, StageSpec] = field(default_factory=dict)
    #: callables ``check(cfg)`` run before any computation; they raise ConfigError
    validators: List[str] = field(default_factory=list)
    #: the objective a sweep optimises when the top-level ``objective`` is unset
    #: (``<stage>.<metric>``; applies only to runs that select that stage)
    objective: Optional[str] = None
    #: callable ``bars(config) -> {stage: [{check, figure, op, bar}]}``: the bars the run
    #: report shows each stage's figures against (None: the stages' verdicts only)
    bars: Optional[str] = None
    #: callable ``summary(run_dir, manifest) -> {rows: [[label, value]], pictures: [{src, alt,
    #: caption}]}``: what the run report shows first (None: no summary)
    summary: Optional[str] = None
    #: callable ``figures(run) -> {row, epsilon, reason}``: what ``python -m pipeline.compare``
    #: shows of each hand's run (None: the comparison is not available)
    comparison: Optional[str] = None
    #: callable ``build(inputs, synthesis, budget, seed, out, log) -> figures``: the one hand
    #: ``python -m pipeline multitask=[...]`` designs for several tasks
    shared_design: Optional[str] = None


@dataclass
class CacheConfig:
    #: None: <paths.outputs>/cache
    dir: Optional[str] = spec(None, pattern=r".*\S.*", pattern_says="must not be empty")
    #: libraries whose major version enters every cache key
    libraries: List[str] = field(
        default_factory=lambda: ["numpy", "scipy", "cvxpy", "clarabel", "coal", "pin",
                                 "open3d", "mcap"]
    )


@dataclass
class PathsConfig:
    #: runs, multirun sweeps and (unless cache.dir says otherwise) the cache live here
    outputs: str = spec("outputs", pattern=r".*\S.*",
                        pattern_says="must name a directory (empty is not allowed)")


@dataclass
class DaskConfig:
    #: an existing scheduler (tcp://host:port, tls://...) or None for a local cluster
    address: Optional[str] = spec(None, pattern=r"\S+", pattern_says="a scheduler address")
    #: processes of the local cluster
    workers: int = spec(2, ge=1)


@dataclass
class Config:
    task: TaskConfig = MISSING
    object: ObjectConfig = MISSING
    hand: Dict[str, Any] = field(default_factory=dict)
    stage: Dict[str, Any] = field(default_factory=dict)
    profile: Dict[str, Any] = field(default_factory=dict)
    #: the perturbation set (checked by stages.params.check_params)
    robustness: Dict[str, Any] = field(default_factory=dict)
    #: a grasp of the taxonomy (pipeline=grasp; checked by stages.params.check_grasp)
    grasp: Dict[str, Any] = field(default_factory=dict)
    dask: DaskConfig = field(default_factory=DaskConfig)
    pipeline: PipelineConfig = field(default_factory=PipelineConfig)
    paths: PathsConfig = field(default_factory=PathsConfig)
    cache: CacheConfig = field(default_factory=CacheConfig)
    #: run only these stages (and what they need); empty: all
    stages: List[str] = field(default_factory=list)
    #: run up to and including this stage
    until: Optional[str] = None
    #: recompute these stages even when cached ("all" for every stage)
    force: List[str] = field(default_factory=list)
    seed: int = spec(0, ge=0)
    #: show progress bars (off automatically when stdout is not a terminal)
    progress: bool = True
    #: what the task function returns to an optimising sweeper (Optuna, Nevergrad):
    #: ``<stage>.<metric>``, a number the stage writes to its metrics.json; unset: the DAG's
    #: ``pipeline.objective``. The sweeper's direction says whether it is minimised.
    objective: Optional[str] = spec(None, pattern=r"[A-Za-z0-9_]+\.[A-Za-z0-9_.]+",
                                    pattern_says="<stage>.<metric>")


def register() -> None:
    """``config_schema`` in Hydra's ConfigStore, which the primary config's defaults list
    names: done by everything that composes the project's configs (the app, the guard),
    not on import, so that a run whose composed config is remembered never loads Hydra."""
    from hydra.core.config_store import ConfigStore

    ConfigStore.instance().store(name="config_schema", node=Config)
