"""Floating-stage solver benchmark on one task (default vertical_flip, full profile).

From the same initial guess and on the same objective (the final continuation step's weights),
compare: this project's sparse Levenberg-Marquardt; scipy ``least_squares`` (trf, sparse
Jacobian, bounds); scipy L-BFGS-B with finite-difference gradients, run until it reaches our
final cost or for 60x our time (``BENCH_BUDGET`` sets another multiple). Prints a table.

    .venv/bin/python benchmarks/floating.py [task] [overrides ...]
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from omegaconf import OmegaConf  # noqa: E402

from pipeline.compose import compose_config  # noqa: E402
from stages.lib.floating_model.build import bounds, build_model, variable_scale  # noqa: E402
from stages.lib.floating_model.problem import FloatingState  # noqa: E402
from stages.floating.solve import initial_guess, make_cost  # noqa: E402
from stages.lib.optimisation.solver import levenberg_marquardt  # noqa: E402
from stages.lib.tasks.model import ObjectModel  # noqa: E402
from stages.lib.tasks.motion import expand  # noqa: E402


#: how long L-BFGS-B may run, in multiples of our solve time (BENCH_BUDGET overrides)
BUDGET = float(__import__("os").environ.get("BENCH_BUDGET", "60"))


def main(argv: list[str]) -> None:
    task_name = argv[0] if argv else "vertical_flip"
    cfg = OmegaConf.to_container(compose_config([f"task={task_name}", *argv[1:]]),
                                 resolve=True)
    task, params = cfg["task"], cfg["stage"]["floating"]
    path = expand(task, cfg["profile"]["motion"]["dt_scale"])
    goals = {**path.arrays(), "goal_acc": path.acceleration()}
    model = build_model(task, ObjectModel.from_config(cfg["object"]), goals, params)
    contacts = np.asarray(task["contacts"], float).reshape(-1, 3)
    env = np.asarray(task.get("environment_contacts") or [], float).reshape(-1, 3)
    x0 = initial_guess(model, goals, contacts, env, params["squeeze"])
    cost = make_cost(model, params["weights"], 1.0)
    n = model.layout.n
    lo, hi = bounds(model)

    def evaluate(z, jac=True):
        return cost.evaluate(FloatingState(model, z), n, jac)

    def f_scalar(z):
        r = evaluate(z, False)[0]
        return float(r @ r)

    rows = []
    f0 = f_scalar(x0)
    t0 = time.perf_counter()
    sol = params["solver"]
    lm = levenberg_marquardt(evaluate, x0, lo, hi, max_iterations=200, ftol=sol["ftol"],
                             gtol=sol["gtol"], x_scale=variable_scale(model),
                             max_step=sol["max_step"], curvature_floor=sol["curvature_floor"])
    t_lm = time.perf_counter() - t0
    rows.append(("sparse LM (ours)", t_lm, lm.cost, lm.iterations, lm.status))

    from scipy.optimize import least_squares, minimize

    # scipy wants lower < upper: the poses held on the commanded path are left out of its
    # variables (ours holds them through equal bounds), so all three solve the same problem
    free = lo < hi
    x_held = np.clip(x0, lo, hi)

    def full(z):
        x = x_held.copy()
        x[free] = z
        return x

    z0, zlo, zhi = x_held[free], lo[free], hi[free]
    t0 = time.perf_counter()
    ls = least_squares(lambda z: evaluate(full(z), False)[0], z0,
                       jac=lambda z: evaluate(full(z), True)[1][:, free], bounds=(zlo, zhi),
                       method="trf", x_scale="jac", max_nfev=400, ftol=1e-10, xtol=1e-12,
                       gtol=1e-12)
    t_ls = time.perf_counter() - t0
    rows.append(("scipy least_squares trf (sparse J)", t_ls, 2 * ls.cost, ls.nfev, ls.status))

    budget = BUDGET * t_lm
    best = {"f": f0, "t_reach": None}
    t0 = time.perf_counter()

    def cb(intermediate_result):
        f = float(intermediate_result.fun)
        best["f"] = min(best["f"], f)
        if best["t_reach"] is None and f <= lm.cost:
            best["t_reach"] = time.perf_counter() - t0
            raise StopIteration
        if time.perf_counter() - t0 > budget:
            raise StopIteration

    res = minimize(lambda z: f_scalar(full(z)), z0, method="L-BFGS-B", jac="2-point",
                   bounds=list(zip(zlo, zhi)), callback=cb,
                   options={"maxiter": 100000, "maxfun": 10**9})
    t_lb = time.perf_counter() - t0
    best["f"] = min(best["f"], float(res.fun))
    reached = best["t_reach"] is not None
    rows.append(("scipy L-BFGS-B, finite-difference gradient", best["t_reach"] or t_lb,
                 best["f"], res.nit, "reached our cost" if reached else
                 f"stopped at {BUDGET:g}x our time ({budget:.1f} s)"))

    print(f"task {task_name}: {model.T} frames, {model.N} contacts, {n} variables "
          f"({int(free.sum())} free, the rest held on the commanded path); "
          f"start cost {f0:.4g}")
    print(f"{'solver':<44} {'seconds':>9} {'final cost':>12} {'iters':>7}  status")
    for name, sec, f, it, st in rows:
        print(f"{name:<44} {sec:9.2f} {f:12.5g} {it:7d}  {st}")
    ratio = (best["t_reach"] or t_lb) / t_lm
    print(f"L-BFGS-B time / ours: {ratio:.1f}x" + ("" if reached else
          " (a lower bound: it had not reached our cost)"))
    print(f"least_squares time / ours: {t_ls / t_lm:.1f}x")


if __name__ == "__main__":
    main(sys.argv[1:])
