"""Initialising and solving the floating problem with a continuation schedule."""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

import numpy as np

from stages.lib.floating_model.build import bounds, variable_scale
from stages.lib.floating_model.names import PHYSICS
from stages.lib.floating_model.problem import FloatingModel, FloatingState, required_wrench
from stages.lib.floating_model.terms import TERMS
from stages.lib.geometry import so3
from stages.lib.optimisation.cost import CostSum, check_weights
from stages.lib.optimisation.solver import levenberg_marquardt

#: every term of the floating cost: the floating-contact terms
TERM_NAMES = tuple(TERMS)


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
    held = np.asarray(model.held_frames, dtype=np.int64)
    if len(held):  # a held pose is the commanded one: noise would move the reference
        before = L.split(x)
        v["p"][held], v["delta"][held] = before["p"][held], before["delta"][held]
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
    check_weights(weights, TERM_NAMES)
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
