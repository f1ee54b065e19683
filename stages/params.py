"""Schemas of the nodes the stages own: ``stage`` (weights and solver settings) and
``profile`` (budgets and size limits), checked before any computation (named in the DAG's
validators). A misspelt key, a wrong type, a negative count or weight, an empty schedule is
one line naming the key, not a failed stage or a nonsense result."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Tuple

from omegaconf import DictConfig, OmegaConf

from pipeline.schema import ObjectConfig, PoseConfig, spec
from pipeline.validate import check_node, unknown_key
from stages.lib.floating_model.names import TERMS as CONTACT_TERMS

#: every term weight: a finite number >= 0 (0 switches the term off)
WEIGHT = {"ge": 0.0}

#: the term names each stage's cost takes a weight for, in the order the cost adds them. The
#: costs check their weights against their registries of term classes (``TERM_NAMES`` in
#: stages.floating.solve, stages.lib.mechanism.solve and stages.lib.whole_hand_model.solve),
#: which need the numerical libraries; these plain names let a misspelt weight be refused
#: before anything runs, and the tests hold the two equal.
WEIGHT_NAMES: Dict[str, Tuple[str, ...]] = {
    "floating": CONTACT_TERMS,
    "synthesis": ("eeTarget", "fingerContactDistSurface", "fingerLengthRegularization",
                  "fingerMinLengthCost", "jointLimits", "fingerAcceleration", "fingerPositions",
                  "axisNorm", "jacNull", "torque", "jointVelocityLimits", "fingertipFront",
                  "collision"),
    "whole_hand": CONTACT_TERMS + ("ci_finger", "fingertipSurface", "fingerFrictionCone",
                                   "jacNull", "torque", "fingerAcceleration", "jointLimits",
                                   "jointAcceleration", "ci_object_slippage",
                                   "ci_finger_slippage", "jointVelocityLimits",
                                   "jointAccelerationLimits", "fingertipFront", "noSlip",
                                   "collision"),
}


def _weights() -> Dict[str, float]:
    return spec({}, values=WEIGHT)


@dataclass
class ScheduleStep:
    #: multiplies the physics weights (linMomentum, angMomentum, frictionCone)
    physics: float = spec(gt=0.0)
    iterations: int = spec(ge=1)
    noise: float = spec(0.0, ge=0.0)


@dataclass
class FloatingSolver:
    ftol: float = spec(gt=0.0)
    gtol: float = spec(gt=0.0)
    max_step: float = spec(gt=0.0)
    curvature_floor: float = spec(gt=0.0)


@dataclass
class WholeHandSolver(FloatingSolver):
    stall_window: int = spec(0, ge=0)
    stall_tol: float = spec(0.0, ge=0.0)


@dataclass
class MotionParams:
    pass


@dataclass
class FloatingRecovery:
    """One more attempt at a floating plan that fell short, from the initial guess again."""
    #: named in metrics.json (``recovery``) and the report when its plan is the one kept
    name: str = spec()
    #: the continuation schedule of this attempt (null: the stage's own)
    schedule: Optional[List[ScheduleStep]] = None
    #: factors on the stage's term weights for this attempt
    weight_factors: Dict[str, float] = _weights()
    #: added to the run's seed: another noise stream between continuation steps
    seed_offset: int = spec(0, ge=0)


@dataclass
class FloatingParams:
    weights: Dict[str, float] = _weights()
    schedule: List[ScheduleStep] = spec([], min_items=1)
    #: tried in order when the plan falls short; the first valid plan is kept
    recoveries: List[FloatingRecovery] = spec([])
    alpha: float = spec(gt=0.0)
    eta: float = spec(gt=0.0)
    eps_f: float = spec(gt=0.0)
    rot_scale: float = spec(gt=0.0)
    squeeze: float = spec(ge=0.0)
    c_keep: float = spec(ge=0.0, lt=1.0)
    #: hold the object on the commanded path at every goal frame (a constraint, not a cost)
    hold_path: bool = True
    solver: FloatingSolver = spec()


@dataclass
class SynthesisParams:
    weights: Dict[str, float] = _weights()
    start_joints: int = spec(ge=1)
    max_joints: int = spec(ge=1)
    starts: int = spec(ge=1)
    iterations: int = spec(ge=1)
    polish_iterations: int = spec(0, ge=0)
    track_tol: float = spec(gt=0.0)
    ratio_tol: float = spec(gt=0.0)
    on_short: str = spec("fail", choices=("continue", "fail"))
    l_min: float = spec(gt=0.0)
    tip_radius: float = spec(gt=0.0)
    link_radius: float = spec(gt=0.0)
    joint_limit_deg: float = spec(gt=0.0, le=180.0)
    tau_max: float = spec(gt=0.0)
    #: the designed joints' speed (rad/s) and acceleration (rad/s^2) limits
    v_max: float = spec(gt=0.0)
    a_max: float = spec(gt=0.0)
    density: float = spec(gt=0.0)
    eps: float = spec(gt=0.0)
    lam: float = spec(ge=0.0)
    #: a design solve stops once its cost falls by less than stall_tol (relative) over
    #: stall_window steps (0: never)
    stall_window: int = spec(ge=0)
    stall_tol: float = spec(ge=0.0)


@dataclass
class WholeHandParams:
    weights: Dict[str, float] = _weights()
    iterations: int = spec(ge=1)
    #: the hand contacts' forces within this fraction of their friction cones, where a
    #: frame can be balanced so (1: the full cones)
    friction_margin: float = spec(1.0, gt=0.0, le=1.0)
    #: and every active fingertip pressing with at least this normal force (N)
    normal_min: float = spec(0.0, ge=0.0)
    #: collision samples between consecutive frames
    substeps: int = spec(ge=0, le=16)
    eps: float = spec(gt=0.0)
    lam: float = spec(ge=0.0)
    solver: WholeHandSolver = spec()


@dataclass
class GraspQualityParams:
    #: a friction pyramid needs at least three edges to enclose the normal
    edges: int = spec(ge=3)
    exact_tol: float = spec(gt=0.0, lt=1.0)
    linf_hull: bool = False
    cone: str = spec("exact", choices=("exact", "pyramid"))
    max_normal_force: float = spec(gt=0.0)


@dataclass
class ContactsParams:
    approach_deg: float = spec(gt=0.0, le=180.0)
    tip_radius: float = spec(gt=0.0)
    table_clearance: float = spec(ge=0.0)
    edge_margin: float = spec(ge=0.0)
    edges: int = spec(ge=3)
    exact_tol: float = spec(gt=0.0, lt=1.0)


@dataclass
class SimSceneParams:
    timestep: float = spec(gt=0.0, le=0.01)
    impratio: float = spec(ge=1.0)
    noslip_iterations: int = spec(ge=0)
    #: contact time constant (s) and damping ratio
    solref: List[float] = spec([], length=2)
    solimp: List[float] = spec([], length=5)
    #: per joint: a drive's reflected inertia (kg m^2) and viscous friction (N m s/rad)
    armature: float = spec(ge=0.0)
    damping: float = spec(ge=0.0)


@dataclass
class SqueezeParams:
    #: every contact force inside this fraction of its friction cone
    friction_margin: float = spec(gt=0.0, le=1.0)
    #: and pressing with at least this normal force (N)
    normal_min: float = spec(ge=0.0)


@dataclass
class ObjectFeedbackParams:
    #: natural frequency (rad/s) and damping ratio of the object on its corrective spring
    omega: float = spec(gt=0.0)
    xi: float = spec(ge=0.0)
    #: integral time (s); 0 switches the integral off
    integral_time: float = spec(ge=0.0)
    #: the corrective wrench's limits per component: force (N), moment (N m)
    force_max: float = spec(gt=0.0)
    moment_max: float = spec(gt=0.0)
    #: the corrected fingertip forces stay inside this fraction of the friction cone
    friction_margin: float = spec(gt=0.0, le=1.0)
    #: seconds between two updates: the rate at which the object's pose is measured
    period: float = spec(gt=0.0)


@dataclass
class TrackParams:
    #: the joint error (rad) at which the PD alone gives the drive's full torque
    full_torque_error: float = spec(gt=0.0)
    damping_ratio: float = spec(ge=0.0)
    #: an internal squeeze added to the plan's forces (null: the plan's forces as they are)
    squeeze: Optional[SqueezeParams] = None
    #: object-pose feedback (null: none)
    object_feedback: Optional[ObjectFeedbackParams] = None


@dataclass
class StepParams:
    #: when the step is commanded (s, from the plan's start)
    at: float = spec(ge=0.0)
    #: rotation vector in the virtual object frame's axes (rad)
    rotation: List[float] = spec([0.0, 0.0, 0.0], length=3)
    #: translation in world axes (m)
    translation: List[float] = spec([0.0, 0.0, 0.0], length=3)


@dataclass
class LiftParams:
    #: index of the finger among the virtual object's fingers
    finger: int = spec(ge=0)
    start: float = spec(ge=0.0)
    end: float = spec(ge=0.0)
    #: added to the finger's connecting rest length (m)
    distance: float = spec(gt=0.0)


@dataclass
class ObjectImpedanceParams:
    #: object stiffness in the virtual frame: translation (N/m), rotation (N m/rad)
    K_t: List[float] = spec([], length=3, items={"gt": 0.0})
    K_r: List[float] = spec([], length=3, items={"gt": 0.0})
    #: connecting spring stiffness (N/m)
    K_conn: float = spec(gt=0.0)
    #: damping ratio of every shaped coordinate
    xi: float = spec(ge=0.0)
    #: damping caps: translation (N s/m), rotation (N m s/rad), connecting (N s/m)
    damping_max: List[float] = spec([], length=3, items={"ge": 0.0})
    #: viscous damping on every coordinate (N m s/rad), for the null space of the shaping
    joint_damping: float = spec(ge=0.0)
    #: the preload keeps fingertip forces within this fraction of the friction coefficient
    friction_margin: float = spec(gt=0.0, le=1.0)
    #: each connecting spring's tension on a contact, at least and at most (N)
    preload_min: float = spec(ge=0.0)
    preload_max: float = spec(gt=0.0)
    step: Optional[StepParams] = None
    lift: Optional[LiftParams] = None


@dataclass
class SimulateParams:
    controller: str = spec("track", choices=("track", "object_impedance"))
    #: seconds the object is held in place while the grasp closes, before the plan runs
    settle: float = spec(ge=0.0)
    scene: SimSceneParams = spec()
    track: TrackParams = spec()
    object_impedance: ObjectImpedanceParams = spec()


@dataclass
class RefineParameter:
    #: a numeric setting under stage.simulate, dotted (track.damping_ratio)
    path: str = spec(pattern=r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*",
                     pattern_says="a dotted path under stage.simulate")
    low: float = spec()
    high: float = spec()
    #: searched on a log scale (low > 0)
    log: bool = False


@dataclass
class RefineHand:
    #: each link length, finger base coordinate (palm frame) and fingertip radius within
    #: +- this of the design (m), each joint axis within this angle (deg); 0 keeps it
    link_length: float = spec(0.0, ge=0.0, le=0.01)
    base_position: float = spec(0.0, ge=0.0, le=0.01)
    axis_deg: float = spec(0.0, ge=0.0, le=15.0)
    tip_radius: float = spec(0.0, ge=0.0, le=0.005)
    #: the whole-hand solve's iterations for a changed hand's plan, warm from the design's
    iterations: int = spec(60, ge=1)


@dataclass
class RefineParams:
    parameters: List[RefineParameter] = spec([], min_items=1)
    #: the mechanism searched too (null: the controller's settings only)
    hand: Optional[RefineHand] = None
    sigma0: float = spec(gt=0.0, le=1.0)
    error_weight: float = spec(ge=0.0)
    #: seeds CMA-ES (the perturbation draws have the robustness node's seed)
    seed: int = spec(0, ge=0)


@dataclass
class BoughtPart:
    #: what the bill of materials calls it, and its mass (kg)
    name: str = spec()
    mass: float = spec(ge=0.0)


@dataclass
class BearingParams(BoughtPart):
    #: its outer diameter and width (m), seated in the child's boss
    outer_diameter: float = spec(gt=0.0)
    width: float = spec(gt=0.0)


@dataclass
class ServoParams(BoughtPart):
    #: stall torque (N m) and speed without load (rad/s), from its datasheet
    torque: float = spec(gt=0.0)
    speed: float = spec(gt=0.0)


@dataclass
class FabricateParams:
    #: the joint shafts: diameter (m) and the density of their steel (kg/m^3)
    shaft_diameter: float = spec(gt=0.0)
    shaft_density: float = spec(gt=0.0)
    bearing: BearingParams = spec()
    #: the gap between the two halves of a joint (m)
    clearance: float = spec(gt=0.0)
    #: segments of a full circle in the solids
    segments: int = spec(ge=12)
    #: the drives' torque and speed over the peaks the plan and the simulations ask for
    safety_factor: float = spec(ge=1.0)
    #: the servos a drive is chosen from, the smallest that covers it
    servos: List[ServoParams] = spec([], min_items=1)


@dataclass
class GraspParams:
    #: friction coefficient of every contact
    mu: float = spec(gt=0.0)
    #: a taking-part finger's closing rates (rad per step, per coordinate) unless the grasp
    #: gives its own; a finger that takes no part stands at ``aside_deg``
    closing: List[float] = spec([], numbers=True)
    aside_deg: List[float] = spec([], numbers=True)
    #: the closing step (deg, the fastest coordinate's) and the most steps
    step_deg: float = spec(gt=0.0, le=10.0)
    max_steps: int = spec(ge=1)
    #: a body this close (m) touches; a step that goes further in (m) is cut back; the bar
    #: on the closed grasp's deepest link (m)
    touch: float = spec(gt=0.0)
    tolerance: float = spec(gt=0.0)
    penetration_max: float = spec(gt=0.0)
    #: the disturbance force (N) added to the weight along each palm-frame direction
    disturbance: float = spec(ge=0.0)
    #: the finger pads' Young's modulus (Pa) and Poisson ratio (Hertz contact)
    pad_modulus: float = spec(gt=0.0)
    pad_poisson: float = spec(ge=0.0, le=0.5)
    #: the length (m) torques are divided by in the wrench space (null: the object's
    #: bounding radius)
    torque_length: Optional[float] = spec(None, gt=0.0)


@dataclass
class GraspTaxonomy:
    #: Cutkosky's tree: power or precision, prehensile or not, and the object's form
    kind: str = spec(choices=("power", "precision"))
    prehensile: bool = spec()
    form: str = spec(choices=("prismatic", "circular", "flat"))
    #: the grasp's number in Cutkosky's taxonomy (1-16)
    number: int = spec(ge=1, le=16)


@dataclass
class GraspConfig:
    name: str = spec(pattern=r"[A-Za-z0-9_]{1,64}")
    taxonomy: GraspTaxonomy = spec()
    object: ObjectConfig = spec()
    #: the object's pose in the right hand's palm frame (the left hand takes its mirror)
    pose: PoseConfig = spec()
    #: the fingers that take part
    fingers: List[str] = spec([], min_items=1)
    #: a finger's starting posture (deg per coordinate) and closing rates, where the
    #: defaults (stage.grasp) do not do
    start: Dict[str, List[float]] = spec({})
    closing: Dict[str, List[float]] = spec({})
    #: the direction of gravity in the palm frame
    gravity: List[float] = spec([0.0, 0.0, -1.0], length=3)
    notes: str = ""


def check_grasp(cfg: DictConfig) -> None:
    """``grasp`` against its schema, and its fingers against the hand's."""
    from pipeline.errors import ConfigError

    grasp = OmegaConf.to_container(cfg.grasp, resolve=True) if "grasp" in cfg else {}
    if not grasp:
        raise ConfigError("grasp", "pipeline=grasp needs a grasp: grasp=<name> (conf/grasp/)")
    check_node(GraspConfig, grasp, "grasp")
    if cfg.hand.get("kind") != "reference":
        raise ConfigError("hand", "a grasp is made by a reference hand (hand=human, "
                          "karlsruhe, dlr2)", cfg.hand.get("name"))
    from stages.lib.hands.reference import load

    hand = load(OmegaConf.to_container(cfg.hand, resolve=True))
    names = [f.name for f in hand.fingers]
    dofs = {f.name: f.dof for f in hand.fingers}
    for i, name in enumerate(grasp["fingers"]):
        if name not in names:
            raise unknown_key(f"grasp.fingers[{i}]", name, names)
    params = OmegaConf.to_container(cfg.stage.grasp, resolve=True)
    for key in ("closing", "aside_deg"):
        wrong = sorted({f.dof for f in hand.fingers} - {len(params[key])})
        if wrong:
            raise ConfigError(f"stage.grasp.{key}", f"must be a list of {wrong[0]} numbers "
                              f"(the {hand.name} hand's fingers' coordinates)", params[key])
    for part in ("start", "closing"):
        for name, values in (grasp.get(part) or {}).items():
            if name not in names:
                raise unknown_key(f"grasp.{part}.{name}", name, names)
            if len(values) != dofs[name]:
                raise ConfigError(f"grasp.{part}.{name}",
                                  f"must be a list of {dofs[name]} numbers", values)


@dataclass
class StageParams:
    motion: Optional[MotionParams] = None
    floating: Optional[FloatingParams] = None
    synthesis: Optional[SynthesisParams] = None
    whole_hand: Optional[WholeHandParams] = None
    grasp_quality: Optional[GraspQualityParams] = None
    contacts: Optional[ContactsParams] = None
    simulate: Optional[SimulateParams] = None
    refine: Optional[RefineParams] = None
    fabricate: Optional[FabricateParams] = None
    grasp: Optional[GraspParams] = None


@dataclass
class MotionBudget:
    #: multiplies the task's time step
    dt_scale: float = spec(gt=0.0)


@dataclass
class IterationBudget:
    iteration_scale: float = spec(gt=0.0)


@dataclass
class SynthesisBudget(IterationBudget):
    keyframes: int = spec(2, ge=2)


@dataclass
class SharedDesignBudget(IterationBudget):
    #: keyframes per task at least, or all (every frame); checked by pipeline.multitask,
    #: the only reader
    keyframes: Any = spec("all")


@dataclass
class GraspQualityBudget:
    stride: int = spec(ge=1)
    exact_every: int = spec(ge=1)


@dataclass
class ContactsBudget:
    samples: int = spec(ge=10)
    starts: int = spec(ge=1)
    rounds: int = spec(ge=1)
    candidates: int = spec(ge=1)


@dataclass
class SimulateBudget:
    #: the record (sim.npz, the figures, scene.mcap) keeps every record_every-th step
    record_every: int = spec(ge=1)
    #: perturbed runs beside the nominal one: the first this many draws of the held-out
    #: perturbation set (the ``robustness`` group; 0: the nominal run only)
    perturbed: int = spec(ge=0)
    #: frames of the rendered run (run.webp), evenly over the run
    animation_frames: int = spec(40, ge=2)


@dataclass
class RefineBudget:
    #: training draws per candidate, candidates per generation, generations
    samples: int = spec(ge=1)
    popsize: int = spec(ge=2)
    generations: int = spec(ge=1)


@dataclass
class RobustnessParams:
    """The perturbation set (stages.lib.physics.perturb)."""

    samples: int = spec(ge=1)
    seed: int = spec(ge=0)
    #: scale ranges [low, high] of the mass and the friction coefficient
    mass: List[float] = spec([], length=2, items={"gt": 0.0})
    friction: List[float] = spec([], length=2, items={"gt": 0.0})
    #: the start offsets' largest size, position (m) and rotation (deg); half-widths of the
    #: tip radius and link length changes (m)
    position: float = spec(ge=0.0)
    rotation_deg: float = spec(ge=0.0, le=180.0)
    tip_radius: float = spec(ge=0.0)
    link_length: float = spec(ge=0.0)
    #: torque noise's standard deviation over each drive's limit
    torque_noise: float = spec(ge=0.0)


@dataclass
class Limits:
    """Sizes refused before anything runs, so that a typo in a time step is one line rather
    than minutes of work ending in MemoryError."""

    #: frames of one plan (the motion's duration over its time step, plus one)
    max_frames: int = spec(5000, ge=2)
    #: variables of one trajectory solve (frames times variables per frame)
    max_variables: int = spec(1_000_000, ge=1)


@dataclass
class ProfileParams:
    name: str = ""
    motion: Optional[MotionBudget] = None
    floating: Optional[IterationBudget] = None
    synthesis: Optional[SynthesisBudget] = None
    shared_design: Optional[SharedDesignBudget] = None
    whole_hand: Optional[IterationBudget] = None
    grasp_quality: Optional[GraspQualityBudget] = None
    contacts: Optional[ContactsBudget] = None
    simulate: Optional[SimulateBudget] = None
    refine: Optional[RefineBudget] = None
    limits: Limits = field(default_factory=Limits)


def limits(cfg: DictConfig) -> Limits:
    node = OmegaConf.to_container(cfg.profile, resolve=True).get("limits") or {}
    return Limits(**node)


def check_params(cfg: DictConfig) -> None:
    """``stage`` and ``profile`` against their schemas, and across fields."""
    stage = OmegaConf.to_container(cfg.stage, resolve=True) if "stage" in cfg else {}
    profile = OmegaConf.to_container(cfg.profile, resolve=True) if "profile" in cfg else {}
    check_node(StageParams, stage or {}, "stage")
    check_node(ProfileParams, profile or {}, "profile")
    for name, known in WEIGHT_NAMES.items():
        # a weight no term reads would leave the term it was meant for switched off
        node = (stage or {}).get(name) or {}
        for term in node.get("weights") or {}:
            if term not in known:
                raise unknown_key(f"stage.{name}.weights.{term}", term, known)
        for i, rec in enumerate(node.get("recoveries") or []):
            for term in (rec or {}).get("weight_factors") or {}:
                if term not in known:
                    raise unknown_key(f"stage.{name}.recoveries[{i}].weight_factors.{term}",
                                      term, known)
    syn = (stage or {}).get("synthesis") or {}
    if "start_joints" in syn and syn["max_joints"] < syn["start_joints"]:
        from pipeline.errors import ConfigError

        raise ConfigError("stage.synthesis.max_joints",
                          f"must be >= stage.synthesis.start_joints ({syn['start_joints']})",
                          syn["max_joints"])
    robust = (OmegaConf.to_container(cfg.robustness, resolve=True)
              if "robustness" in cfg else {}) or {}
    if robust:
        check_node(RobustnessParams, robust, "robustness")
        for key in ("mass", "friction"):
            if robust[key][0] > robust[key][1]:
                from pipeline.errors import ConfigError

                raise ConfigError(f"robustness.{key}", "a range [low, high] with low <= high",
                                  robust[key])
    stages = OmegaConf.to_container(cfg.pipeline, resolve=False).get("stages") or {}
    if "refine" in stages and (stages["refine"] or {}).get("enabled", True):
        check_refine((stage or {}).get("refine"), (stage or {}).get("simulate"))


def check_refine(refine: dict | None, simulate: dict | None) -> None:
    """Each tuned parameter names a number under stage.simulate, within a proper range."""
    from pipeline.errors import ConfigError

    if not refine:
        return
    for i, p in enumerate(refine["parameters"]):
        key = f"stage.refine.parameters[{i}]"
        if not p["low"] < p["high"]:
            raise ConfigError(f"{key}.high", f"must be > low ({p['low']})", p["high"])
        if p.get("log") and p["low"] <= 0:
            raise ConfigError(f"{key}.low", "must be > 0 on a log scale (log: true)", p["low"])
        node: object = simulate or {}
        for part in p["path"].split("."):
            node = node.get(part) if isinstance(node, dict) else None
        if isinstance(node, bool) or not isinstance(node, (int, float)):
            raise ConfigError(f"{key}.path", "a number under stage.simulate (such as "
                              "track.damping_ratio); that setting is "
                              + ("missing" if node is None else "not a number"), p["path"])
    # settings of a controller the run does not use would leave the search nothing to do
    used = (simulate or {}).get("controller", "track")
    other = {"track": "object_impedance", "object_impedance": "track"}.get(used)
    paths = [str(p["path"]) for p in refine["parameters"]]
    if other and all(p.startswith(other + ".") for p in paths):
        raise ConfigError("stage.refine.parameters", f"settings the controller "
                          f"stage.simulate.controller={used} uses (every one given is under "
                          f"{other}.)", paths)
