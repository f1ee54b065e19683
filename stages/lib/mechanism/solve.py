"""Keyframes, initialisation, the continuous solve and the design loop of 000's synthesis."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from stages.lib.geometry import so3
from stages.lib.hands import collision as col
from stages.lib.hands.analysis import track_ik
from stages.lib.hands.controllability import null_residual
from stages.lib.hands.kinematics import finger_fk, tip_point
from stages.lib.hands.morphology import Finger, Hand
from stages.lib.optimisation.cost import CostSum, check_weights
from stages.lib.optimisation.solver import levenberg_marquardt
from stages.lib.mechanism.collision_term import Collision, Obstacle
from stages.lib.mechanism.problem import TERMS, FingerSpec, SynthesisModel, SynthesisState

#: every term of the synthesis cost: the design terms and the collision term
TERM_NAMES = (*TERMS, Collision.name)


def select_keyframes(c: np.ndarray, count: int) -> np.ndarray:
    """Every frame where a contact starts or ends (and its neighbour), the first and the last,
    then the midpoints of the largest gaps until ``count`` frames are chosen."""
    T = len(c)
    on = c > 0.5
    keep = {0, T - 1}
    for t in np.flatnonzero(np.any(on[1:] != on[:-1], axis=1)) + 1:
        keep.update((int(t) - 1, int(t)))
    frames = sorted(keep)
    while len(frames) < min(count, T):
        gaps = np.diff(frames)
        g = int(np.argmax(gaps))
        if gaps[g] < 2:
            break
        frames.insert(g + 1, frames[g] + gaps[g] // 2)
    return np.asarray(frames, dtype=np.int64)


@dataclass
class PlanInPalm:
    """The floating plan at the keyframes, in the palm (hand base) frame."""

    frames: np.ndarray  # (K,)
    times: np.ndarray
    targets: np.ndarray  # (K, N, 3) contact points
    normals: np.ndarray  # (K, N, 3) object's outward normals there
    forces: np.ndarray  # (K, N, 3) force each finger applies to the object (c f)
    c: np.ndarray  # (K, N)
    object_R: np.ndarray  # (K, 3, 3)
    object_p: np.ndarray  # (K, 3)
    base_R: np.ndarray  # palm in the world
    base_p: np.ndarray


def plan_in_palm(plan: Mapping[str, np.ndarray], base_p: np.ndarray, base_q: np.ndarray,
                 frames: np.ndarray) -> PlanInPalm:
    hand = ~plan["contact_is_environment"].astype(bool)
    RbT = so3.to_matrix(so3.conj(base_q))

    def pts(a):
        return np.einsum("ij,knj->kni", RbT, a[frames][:, hand] - base_p)

    def vecs(a):
        return np.einsum("ij,knj->kni", RbT, a[frames][:, hand])

    c = plan["contact_c"][frames][:, hand]
    Ro = so3.to_matrix(plan["object_quat"][frames])
    return PlanInPalm(frames, plan["t"][frames], pts(plan["contact_pos_world"]),
                      vecs(plan["contact_normal_world"]),
                      vecs(plan["contact_force_world"] * plan["contact_c"][..., None]), c,
                      np.einsum("ij,kjl->kil", RbT, Ro),
                      np.einsum("ij,kj->ki", RbT, plan["object_pos"][frames] - base_p),
                      so3.to_matrix(base_q), base_p)


def palm_side(P: PlanInPalm) -> float:
    """+1 when the object is on the palm's +z side, -1 otherwise."""
    return 1.0 if float(np.mean(P.object_p[:, 2])) >= 0 else -1.0


def _base_frame(direction: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    x = direction / np.linalg.norm(direction)
    z = so3.perpendicular(x)
    z = z + 0.05 * rng.normal(size=3)
    z -= (z @ x) * x
    z /= np.linalg.norm(z)
    return so3.from_matrix(np.stack([x, np.cross(z, x), z], axis=1))


def sweep_axis(points: np.ndarray, min_spread: float = 0.005
               ) -> tuple[np.ndarray, np.ndarray] | None:
    """The plane a contact path lies nearest to and the centre of the circle through it, when
    the path sweeps round (its second principal extent above ``min_spread``): a first joint
    about that normal carries the fingertip along the sweep. None for a path that stays near
    a point or a line."""
    mean = points.mean(axis=0)
    d = points - mean
    _, sv, vt = np.linalg.svd(d, full_matrices=False)
    if len(sv) < 3 or sv[1] / np.sqrt(len(points)) < min_spread:
        return None
    uv = d @ vt[:2].T  # in-plane coordinates; circle u^2 + v^2 = 2 a u + 2 b v + k
    A = np.column_stack([2 * uv, np.ones(len(uv))])
    sol = np.linalg.lstsq(A, (uv**2).sum(axis=1), rcond=None)[0]
    return vt[2], mean + sol[:2] @ vt[:2]


def initial_fingers(P: PlanInPalm, dofs: Sequence[int], params: Mapping[str, Any],
                    palm_radius: float, rng: np.random.Generator, variant: int = 0
                    ) -> tuple[list[FingerSpec], list[dict[str, np.ndarray]]]:
    """A straight-ish finger per contact, pointing from its base at the contact's mean
    position, IK putting the tip sphere just outside the object at each keyframe.

    Variant 0 puts the base under the mean contact, an abduction then flexion joints.
    Variants 1 and 2 are for contacts that sweep round (a turned object): the first joint
    turns about the normal of the sweep's plane and the others flex in the plane of that axis
    and the finger; the base goes out to the palm's rim (1), or near the foot of the sweep's
    own axis on the palm, offset towards the contact (2)."""
    r_tip = float(params["tip_radius"])
    r_link = float(params["link_radius"])
    q_lim = np.radians(float(params["joint_limit_deg"]))
    side = palm_side(P)
    specs, blocks = [], []
    for i, k in enumerate(dofs):
        centres = P.targets[:, i] + r_tip * P.normals[:, i]  # tip centre outside the object
        mean = centres.mean(axis=0)
        xy = mean[:2]
        rho = np.linalg.norm(xy)
        sweep = sweep_axis(P.targets[:, i]) if variant in (1, 2) else None
        n_sweep = None if sweep is None else sweep[0]
        base = np.zeros(3)
        if sweep is None:
            base[:2] = xy * min(1.0, 0.8 * palm_radius / max(rho, 1e-9))
        elif variant == 1:
            base[:2] = xy * 0.95 * palm_radius / max(rho, 1e-9)
        else:
            n, centre = sweep
            foot = centre - (centre[2] / n[2]) * n if abs(n[2]) > 0.3 else centre
            off = xy - foot[:2]
            base[:2] = foot[:2] + 0.4 * palm_radius * off / max(np.linalg.norm(off), 1e-9)
        base[:2] += 0.002 * rng.normal(size=2)
        reach = centres - base
        direction = reach.mean(axis=0)
        if abs(direction[2]) < 1e-6:
            direction[2] = side * 1e-3
        quat = _base_frame(direction, rng)
        axes = np.array([[0.0, 0.0, 1.0]] + [[0.0, -1.0, 0.0]] * (k - 1))
        if n_sweep is not None:
            first = so3.to_matrix(quat).T @ n_sweep  # in the base frame
            flex = np.cross(first, [1.0, 0.0, 0.0])
            axes[0] = first
            if np.linalg.norm(flex) > 0.2:
                axes[1:] = flex / np.linalg.norm(flex)
        axes = axes + 0.1 * rng.normal(size=axes.shape)
        total = 1.15 * float(np.linalg.norm(reach, axis=1).max())
        lengths = np.full(k, total / k)
        spec = FingerSpec(f"finger{i}", k, quat, np.full(k, -q_lim), np.full(k, q_lim),
                          np.full(k, float(params["tau_max"])), r_link, r_tip)
        fin = Finger(spec.name, base, quat, axes, lengths, spec.q_min, spec.q_max, spec.tau_max,
                     r_link, r_tip)
        q = track_ik(fin, centres, rng)
        st = finger_fk(fin, q)
        u = np.einsum("kji,kj->ki", st.R_tip, P.targets[:, i] - st.tip)
        n = np.linalg.norm(u, axis=1, keepdims=True)
        u = r_tip * u / np.maximum(n, 1e-12)
        specs.append(spec)
        blocks.append({"b": base, "a": axes, "l": lengths, "q": q, "u": u})
    return specs, blocks


def obstacles(P: PlanInPalm, shape: Any, table: Mapping[str, Any] | None) -> list[Obstacle]:
    K = len(P.frames)
    eye = np.broadcast_to(np.eye(3), (K, 3, 3))
    out = [Obstacle("object", col.object_geometry(shape), P.object_R, P.object_p,
                    radius=shape.bounding_radius())]
    side = palm_side(P)
    # the palm: the half-space behind its plane, away from the object ({side z <= 0})
    n_palm = np.array([0.0, 0.0, side])
    out.append(Obstacle("palm", col.halfspace(n_palm, 0.0), eye, np.zeros((K, 3)),
                        plane=(n_palm, 0.0)))
    if table is not None:
        # the world solid z <= h is n . x <= h - base_z in the palm frame, n = R_base^T e_z
        n = P.base_R.T @ np.array([0.0, 0.0, 1.0])
        offset = float(table["height"]) - float(P.base_p[2])
        out.append(Obstacle("table", col.halfspace(n, offset), eye, np.zeros((K, 3)),
                            plane=(n, offset)))
    return out


@dataclass
class Attempt:
    round: int
    seed: int
    dofs: list[int]
    cost: float
    tracking: list[float]
    ratio: list[float]
    x: np.ndarray = field(repr=False, default=None)
    model: Any = field(repr=False, default=None)
    variant: int = 0  # initial morphology (see initial_fingers)


def make_cost(weights: Mapping[str, float], obst: list[Obstacle]) -> CostSum:
    check_weights(weights, TERM_NAMES)
    cost = CostSum()
    for name, cls in TERMS.items():
        cost.add(cls(), float(weights.get(name, 0.0)))
    cost.add(Collision(obst), float(weights.get(Collision.name, 0.0)))
    return cost


def evaluate_design(model: SynthesisModel, x: np.ndarray) -> tuple[list[float], list[float]]:
    """Per finger: worst tracking error at active keyframes (m), worst controllability
    ratio ||f - J alpha|| / ||f|| at active keyframes."""
    s = SynthesisState(model, x)
    track, ratio = [], []
    for i in range(model.N):
        act = model.c[:, i] > 0.5
        err = np.linalg.norm(s.p[i] - model.targets[:, i], axis=1)
        track.append(float(err[act].max(initial=0.0)))
        J = s.dp[i]["q"]
        f = model.forces[:, i]
        left = np.linalg.norm(null_residual(J, f, model.lam).res, axis=1)
        fn = np.linalg.norm(f, axis=1)
        r = np.where(act & (fn > 1e-9), left / np.maximum(fn, 1e-12), 0.0)
        ratio.append(float(r.max(initial=0.0)))
    return track, ratio


def solve_design(P: PlanInPalm, shape: Any, table: Any, dofs: Sequence[int],
                 params: Mapping[str, Any], palm_radius: float, force_scale: float, seed: int,
                 iterations: int, variant: int = 0,
                 start: tuple[list[FingerSpec], list[dict[str, np.ndarray]]] | None = None,
                 obst: list[Obstacle] | None = None) -> Attempt:
    """One continuous solve from an initial morphology (``variant`` of initial_fingers, or a
    given ``start``, variant -1); ``obst`` replaces the plan's object, palm and table (a
    design over several tasks has an object per task)."""
    rng = np.random.default_rng(seed)
    specs, blocks = start if start is not None else initial_fingers(P, dofs, params,
                                                                    palm_radius, rng, variant)
    model = SynthesisModel(specs, P.times, P.targets, P.c, l_min=float(params["l_min"]),
                           palm_radius=palm_radius, eps=float(params["eps"]), forces=P.forces,
                           force_scale=force_scale, lam=float(params["lam"]),
                           v_max=float(params["v_max"]))
    obst = obst if obst is not None else obstacles(P, shape, table)
    cost = make_cost(params["weights"], obst)
    x0 = model.join(blocks)
    lo = np.full(model.n, -np.inf)
    for o, spec in zip(model.offsets(), specs):
        lo[o["l"]:o["l"] + spec.joints] = 0.0
    res = levenberg_marquardt(lambda z, jac: cost.evaluate(SynthesisState(model, z), model.n,
                                                           jac),
                              x0, lo, None, max_iterations=iterations, ftol=1e-10, gtol=1e-14,
                              stall_window=int(params["stall_window"]),
                              stall_tol=float(params["stall_tol"]))
    track, ratio = evaluate_design(model, res.x)
    return Attempt(0, seed, list(dofs), res.cost, track, ratio, res.x, model, variant)


def grown(best: Attempt, grow: Sequence[int], rng: np.random.Generator
          ) -> tuple[list[FingerSpec], list[dict[str, np.ndarray]]]:
    """The best design with a joint added at the middle of the last segment of each finger in
    ``grow``: at zero angle about the last joint's axis, so the hand starts where it was and
    the optimiser has one more joint to use."""
    model = best.model
    specs, blocks = [], []
    for i, v in enumerate(model.split(best.x)):
        spec = model.fingers[i]
        v = {k: np.array(a, copy=True) for k, a in v.items()}
        if i in grow:
            k = spec.joints
            axis = v["a"][-1] + 0.05 * rng.normal(size=3)
            v["a"] = np.vstack([v["a"], axis])
            v["l"] = np.concatenate([v["l"][:-1], [0.5 * v["l"][-1]] * 2])
            v["q"] = np.column_stack([v["q"], np.zeros(len(v["q"]))])
            spec = FingerSpec(spec.name, k + 1, spec.base_quat,
                              np.append(spec.q_min, spec.q_min[-1]),
                              np.append(spec.q_max, spec.q_max[-1]),
                              np.append(spec.tau_max, spec.tau_max[-1]), spec.link_radius,
                              spec.tip_radius)
        specs.append(spec)
        blocks.append(v)
    return specs, blocks


def design_loop(P: PlanInPalm, shape: Any, table: Any, params: Mapping[str, Any],
                palm_radius: float, force_scale: float, seed: int, iteration_scale: float,
                mapper: Callable | None = None, log: Callable[[str], None] | None = None,
                obst: list[Obstacle] | None = None) -> tuple[Attempt, list[Attempt]]:
    """000's design loop: start every finger with few joints, optimise (seeded multi-start),
    add a joint to each finger whose tracking or controllability stays above its threshold,
    up to the cap; the best design of the last round wins. ``obst`` as for solve_design."""
    N = P.targets.shape[1]
    dofs = [int(params["start_joints"])] * N
    cap = int(params["max_joints"])
    starts = int(params["starts"])
    its = max(1, int(round(float(params["iterations"]) * iteration_scale)))
    attempts: list[Attempt] = []
    best = None
    grow: list[int] = []
    short: list[int] = []
    for rnd in range(cap - dofs[0] + 1):
        seeds = [seed * 1000 + rnd * 100 + s for s in range(starts)]
        args = [(P, shape, table, tuple(dofs), params, palm_radius, force_scale, sd, its, s % 3,
                 None, obst) for s, sd in enumerate(seeds)]
        if best is not None:  # the last round's best, grown, competes with the fresh starts
            args.append((P, shape, table, tuple(dofs), params, palm_radius, force_scale,
                         seeds[-1] + 1, its, -1,
                         grown(best, grow, np.random.default_rng(seeds[-1] + 1)), obst))
        results = (mapper or (lambda fn, xs: [fn(*a) for a in xs]))(solve_design, args)
        for a in results:
            a.round = rnd
        attempts.extend(results)
        best = min(results, key=lambda a: a.cost)
        if log:
            log(f"round {rnd}: joints {dofs}, best cost {best.cost:.3e}, tracking "
                f"{max(best.tracking) * 1e3:.2f} mm, controllability {max(best.ratio):.3f}")
        short = [i for i in range(N) if best.tracking[i] > float(params["track_tol"])
                 or best.ratio[i] > float(params["ratio_tol"])]
        grow = [i for i in short if dofs[i] < cap]
        if not grow:
            break
        for i in grow:
            dofs[i] += 1
    assert best is not None
    polish = int(round(float(params.get("polish_iterations", 0)) * iteration_scale))
    if polish > 0 and short:  # still short at the cap: continue the best solve
        more = solve_design(P, shape, table, best.dofs, params, palm_radius, force_scale,
                            best.seed, polish, -1, grown(best, [], np.random.default_rng(0)),
                            obst)
        more.round = best.round + 1
        attempts.append(more)
        if log:
            log(f"polish: best cost {more.cost:.3e}, tracking {max(more.tracking) * 1e3:.2f} mm,"
                f" controllability {max(more.ratio):.3f}")
        if more.cost < best.cost:
            best = more
    return best, attempts


def to_hand(best: Attempt, palm_radius: float, density: float, v_max: float,
            a_max: float) -> Hand:
    model = best.model
    fingers = []
    for i, v in enumerate(model.split(best.x)):
        spec = model.fingers[i]
        fingers.append(Finger(spec.name, v["b"], spec.base_quat, v["a"], np.maximum(v["l"], 0),
                              spec.q_min, spec.q_max, spec.tau_max, spec.link_radius,
                              spec.tip_radius, v_max=v_max, a_max=a_max))
    return Hand("designed", fingers, density=density, palm_radius=palm_radius)


def keyframe_q(best: Attempt) -> np.ndarray:
    return np.concatenate([v["q"] for v in best.model.split(best.x)], axis=1)


def contact_points(best: Attempt) -> np.ndarray:
    """(K, N, 3) fingertip contact points, palm frame."""
    s = SynthesisState(best.model, best.x)
    return np.stack(s.p, axis=1)


def max_penetration(hand: Hand, q: np.ndarray, obst: list[Obstacle]) -> float:
    """Worst penetration (m) over keyframes: finger-finger, fingers against the object,
    palm (links that start on it excluded) and table, measured by coal."""
    worst = -np.inf
    for k in range(len(q)):
        bodies = col.hand_bodies(hand, q[k])
        for a in range(len(bodies)):
            A = bodies[a]
            TA = col.transform(A.R, A.p)
            for b in range(a + 1, len(bodies)):
                B = bodies[b]
                if B.finger != A.finger:
                    worst = max(worst, col.query(A.geom, TA, B.geom,
                                                 col.transform(B.R, B.p)).penetration)
            for ob in obst:
                if ob.name == "palm" and col.starts_on_palm(hand.fingers[A.finger], A.link):
                    continue
                worst = max(worst, col.query(A.geom, TA, ob.geom,
                                             col.transform(ob.R[k], ob.p[k])).penetration)
    return float(worst)


def tip_point_palm(hand: Hand, q: np.ndarray, u: np.ndarray) -> np.ndarray:
    out = []
    for f, s, uu in zip(hand.fingers, hand.q_slices(), u):
        out.append(tip_point(finger_fk(f, q[:, s]), uu))
    return np.stack(out, axis=1)
