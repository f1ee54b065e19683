"""Building, initialising and solving the floating problem with a continuation schedule."""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np

from stages.floating.problem import PHYSICS, TERMS, FloatingModel, FloatingState
from stages.geometry import so3
from stages.optim.cost import CostSum
from stages.optim.solver import levenberg_marquardt
from stages.tasks.model import ObjectModel, gravity_vector


def build_model(task: Mapping[str, Any], obj: ObjectModel, goals: Mapping[str, np.ndarray],
                params: Mapping[str, Any]) -> FloatingModel:
    """The floating model of a task, from the motion stage's goal path."""
    contacts = np.asarray(task["contacts"], dtype=float).reshape(-1, 3)
    env = np.asarray(task.get("environment_contacts") or [], dtype=float).reshape(-1, 3)
    table = task.get("table")
    if len(env) and table is None:
        raise ValueError("environment_contacts need a table")
    t = goals["t"]
    dt = float(t[1] - t[0])
    goal_frames = np.flatnonzero(goals["goal_mask"])
    goal_frames = np.union1d([0], goal_frames)  # the start pose is held
    ce_frames = np.flatnonzero(goals["ce_mask"])
    mu = np.concatenate([np.full(len(contacts), float(task["mu"])),
                         np.full(len(env), float(table["mu"]) if table else 1.0)])
    fscale = force_scale(obj.mass, gravity_vector(task), goals)
    return FloatingModel(
        shape=obj.shape, mass=obj.mass, inertia=obj.inertia, gravity=gravity_vector(task),
        dt=dt, q_ref=goals["goal_quat"].copy(), n_hand=len(contacts), n_env=len(env), mu=mu,
        table_height=float(table["height"]) if table else 0.0, goal_frames=goal_frames,
        goal_pos=goals["goal_pos"][goal_frames], goal_quat=goals["goal_quat"][goal_frames],
        rot_scale=float(params["rot_scale"]), ce_frames=ce_frames,
        ce_point=goals["ce_point_local"], ce_target=goals["ce_target_world"][ce_frames],
        alpha=float(params["alpha"]) / fscale, eta=float(params["eta"]),
        eps_f=float(params["eps_f"]) * fscale, force_scale=fscale)


def force_scale(mass: float, gravity: np.ndarray, goals: Mapping[str, np.ndarray]) -> float:
    """The size of the forces of a task (N): the larger of the weight and the peak inertial
    load of the goal path. Friction sharpening and force smoothing are relative to it, so that
    a 5 g pencil and a 100 g ball see the same cone penalty."""
    acc = np.linalg.norm(goals["goal_acc"], axis=1).max() if "goal_acc" in goals else 0.0
    return float(max(mass * np.linalg.norm(gravity), mass * acc, 1e-4))


def required_wrench(model: FloatingModel, state: FloatingState) -> tuple[np.ndarray, np.ndarray]:
    """The net contact force (world) and torque about the centre of mass (world) that the
    motion of ``state`` needs: m (x'' - g) and R (I w' + w x I w)."""
    force = model.mass * (state.acc - model.gravity)
    torque = np.einsum("tab,tb->ta", state.Rm, state.Ldot)
    return force, torque


def static_forces(model: FloatingModel, state: FloatingState, c: np.ndarray,
                  squeeze: float) -> np.ndarray:
    """Least-squares forces per frame that produce the required wrench with the active
    contacts, nearest to a small inward squeeze (so that friction has a normal force to act
    on): f = f0 + A^+ (b - A f0)."""
    T, N = model.T, model.N
    force, torque = required_wrench(model, state)
    axis = np.where(model.is_env[None, :, None], np.array([0.0, 0.0, 1.0]),
                    -np.einsum("tab,tjb->tja", state.Rm, state.n_b))
    f = np.zeros((T, N, 3))
    for t in range(T):
        act = c[t] > 0.5
        if not act.any():
            continue
        k = np.flatnonzero(act)
        A = np.zeros((6, 3 * len(k)))
        for i, j in enumerate(k):
            A[:3, 3 * i:3 * i + 3] = np.eye(3)
            A[3:, 3 * i:3 * i + 3] = so3.skew(state.Rr[t, j])
        f0 = (squeeze * model.force_scale * axis[t, k]).ravel()
        b = np.concatenate([force[t], torque[t]])
        sol = f0 + np.linalg.lstsq(A, b - A @ f0, rcond=None)[0]
        f[t, k] = sol.reshape(-1, 3)
    return f


def initial_guess(model: FloatingModel, goals: Mapping[str, np.ndarray],
                  contacts: np.ndarray, env: np.ndarray, squeeze: float) -> np.ndarray:
    """Object on its goal path, contacts where the task puts them, hand contacts active,
    environment contacts active while their point is on the table, balancing forces."""
    T, N = model.T, model.N
    L = model.layout
    r = np.broadcast_to(np.vstack([contacts, env]), (T, N, 3)).copy()
    c = np.ones((T, N))
    if model.n_env:
        w = goals["goal_pos"][:, None, :] + so3.rotate(goals["goal_quat"][:, None, :], env)
        c[:, model.n_hand:] = (np.abs(w[..., 2] - model.table_height) < 1e-3).astype(float)
    x = L.join(goals["goal_pos"], np.zeros((T, 3)), np.zeros((T, N, 3)), r, c)
    state = FloatingState(model, x)
    f = static_forces(model, state, c, squeeze)
    return L.join(goals["goal_pos"], np.zeros((T, 3)), f, r, c)


def bounds(model: FloatingModel) -> tuple[np.ndarray, np.ndarray]:
    L = model.layout
    lo = np.full(L.n, -np.inf)
    hi = np.full(L.n, np.inf)
    t, j = np.meshgrid(np.arange(model.T), np.arange(model.N), indexing="ij")
    ci = L.C(t.ravel(), j.ravel())
    lo[ci], hi[ci] = 0.0, 1.0
    return lo, hi


def variable_scale(model: FloatingModel) -> np.ndarray:
    """Typical magnitudes: positions a tenth of the object, rotations 0.1 rad, forces the
    task's force scale, contact points a tenth of the object, c one."""
    L = model.layout
    size = model.shape.bounding_radius()
    T, N = model.T, model.N
    return L.join(np.full((T, 3), 0.1 * size), np.full((T, 3), 0.1),
                  np.full((T, N, 3), model.force_scale), np.full((T, N, 3), 0.1 * size),
                  np.ones((T, N)))


def recentre(model: FloatingModel, x: np.ndarray) -> np.ndarray:
    """Fold the rotation vectors into the reference orientations (q_ref <- q, delta <- 0), so
    the local parameterisation stays small and regular."""
    L = model.layout
    v = L.split(x)
    q = so3.mul(so3.exp(v["delta"]), model.q_ref)
    model.q_ref = so3.continuous(so3.normalize(q))
    return L.join(v["p"], np.zeros_like(v["delta"]), v["f"], v["r"], v["c"])


def noise(model: FloatingModel, x: np.ndarray, sigma: float, rng: np.random.Generator
          ) -> np.ndarray:
    """Seeded perturbation between continuation steps, in each variable's own scale."""
    if sigma <= 0:
        return x
    L = model.layout
    v = L.split(x)
    size = model.shape.bounding_radius()
    fscale = model.force_scale
    v = {k: a.copy() for k, a in v.items()}
    v["p"] += sigma * size * rng.normal(size=v["p"].shape)
    v["delta"] += sigma * rng.normal(size=v["delta"].shape)
    v["f"] += sigma * fscale * rng.normal(size=v["f"].shape)
    v["r"] += sigma * size * rng.normal(size=v["r"].shape)
    v["c"] = np.clip(v["c"] + sigma * rng.normal(size=v["c"].shape), 0.0, 1.0)
    return L.join(v["p"], v["delta"], v["f"], v["r"], v["c"])


@dataclass
class Continuation:
    x: np.ndarray
    iterations: int
    converged: bool
    status: str
    costs: dict[str, float]
    steps: list[dict] = field(default_factory=list)
    seconds: float = 0.0


def make_cost(model: FloatingModel, weights: Mapping[str, float], physics: float) -> CostSum:
    cost = CostSum()
    for name, cls in TERMS.items():
        w = float(weights.get(name, 0.0))
        if name == "ceTracking" and len(model.ce_frames) == 0:
            w = 0.0
        if name == "ci_environment" and model.n_env == 0:
            w = 0.0
        if name in PHYSICS:
            w *= physics
        cost.add(cls(), w)
    return cost


def solve(model: FloatingModel, x0: np.ndarray, params: Mapping[str, Any], seed: int,
          iteration_scale: float = 1.0,
          progress: Callable[[str, int, int, float, dict], None] | None = None
          ) -> Continuation:
    """Run the continuation schedule: task terms first, physics weights raised step by step,
    seeded noise between steps, re-centring the orientation parameterisation each time."""
    rng = np.random.default_rng(seed)
    lo, hi = bounds(model)
    x = x0
    weights = params["weights"]
    steps = []
    total_it = 0
    t0 = time.perf_counter()
    result = None
    schedule = list(params["schedule"])
    for k, step in enumerate(schedule):
        if k > 0:
            x = noise(model, x, float(step.get("noise", 0.0)), rng)
        x = recentre(model, x)
        cost = make_cost(model, weights, float(step["physics"]))
        n = model.layout.n

        def evaluate(z: np.ndarray, jac: bool):
            return cost.evaluate(FloatingState(model, z), n, jac)

        max_it = max(1, int(round(float(step["iterations"]) * iteration_scale)))

        def cb(it: int, f: float, costs: dict, step_norm: float, lam: float,
               _k: int = k, _max: int = max_it) -> None:
            if progress is not None:
                progress(f"step {_k + 1}/{len(schedule)}", it, _max, f, costs)

        result = levenberg_marquardt(evaluate, x, lo, hi, max_iterations=max_it,
                                     ftol=float(params["solver"]["ftol"]),
                                     gtol=float(params["solver"]["gtol"]), callback=cb,
                                     x_scale=variable_scale(model),
                                     max_step=float(params["solver"]["max_step"]),
                                     curvature_floor=float(params["solver"]["curvature_floor"]))
        x = result.x
        total_it += result.iterations
        _, _, costs = evaluate(x, False)
        steps.append({"physics": float(step["physics"]), "iterations": result.iterations,
                      "status": result.status, "cost": result.cost, **costs})
    x = recentre(model, x)
    assert result is not None
    final = make_cost(model, weights, 1.0)
    _, _, costs = final.evaluate(FloatingState(model, x), model.layout.n, False)
    return Continuation(x, total_it, result.converged, result.status, costs, steps,
                        time.perf_counter() - t0)
