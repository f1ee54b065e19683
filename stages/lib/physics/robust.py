"""Figures of a batch of perturbed runs: the success rate, error percentiles and failure
causes the robustness stage reports, and the cost the refinement minimises.

Two disjoint sets come from one ``robustness`` node: the held-out set (``samples``
independent draws) that both stages judge a controller on, and the training draws the
refinement optimises on (a Latin hypercube). They are separate streams of the node's seed,
so no training draw is ever a held-out one.
"""
from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from stages.lib.physics.loop import MAX_POS_TOL, MAX_ROT_TOL_DEG
from stages.lib.physics.perturb import AXES, Perturbation, draw

#: the streams of a robustness seed: the held-out set the results are judged on, the
#: refinement's training draws, and its validation draws (its winner checked on draws it
#: was not chosen on)
HELD_OUT, TRAINING, VALIDATION = 0, 1, 2
#: a failed run's cause, by the first words of its line (stages.lib.physics.loop.cause)
CAUSES = ("blow-up", "dropped", "torque saturation", "finger collision", "slip", "other")
#: a run's error over the success bar counts at most this much towards the cost
ERROR_CAP = 2.0


def perturbation_set(cfg: Mapping[str, Any], n_links: int, stream: int = HELD_OUT,
                     n: int | None = None) -> list[Perturbation]:
    """The held-out set (``cfg['samples']`` independent draws) or ``n`` training or
    validation draws (a Latin hypercube: a few draws that cover every range, so that the
    refinement is not tuned to a corner of the set)."""
    count = int(cfg["samples"]) if n is None else int(n)
    return draw(cfg, count, _seed(int(cfg["seed"]), stream), n_links,
                latin=stream != HELD_OUT)


def first_draws(cfg: Mapping[str, Any], n_links: int, n: int) -> list[Perturbation]:
    """The first n draws of the held-out set (its first n whatever its size): the perturbed
    runs a simulation makes beside its nominal one."""
    return perturbation_set({**cfg, "samples": max(int(cfg["samples"]), n)}, n_links)[:n]


def _seed(seed: int, stream: int) -> int:
    # one integer per (seed, stream), stable across numpy versions
    return int(np.random.SeedSequence([seed, stream]).generate_state(1)[0])


def cause_of(line: str) -> str:
    for c in CAUSES[:-1]:
        if line.startswith(c):
            return c
    return "other"


def run_error(out: Mapping[str, Any], cap: bool = True) -> float:
    """A run's largest tracking error over the success bar (the larger of position and
    orientation), capped (unless ``cap`` is False); a run whose figures are missing counts
    as the cap (or as infinite)."""
    e = max(float(out["position_error_max"]) / MAX_POS_TOL,
            float(out["orientation_error_max_deg"]) / MAX_ROT_TOL_DEG)
    if not np.isfinite(e):
        return ERROR_CAP if cap else np.inf
    return min(e, ERROR_CAP) if cap else e


def cost(outs: Sequence[Mapping[str, Any]], error_weight: float) -> float:
    """Failure rate plus ``error_weight`` times the mean capped error: what CMA-ES
    minimises."""
    fail = 1.0 - float(np.mean([bool(o["success"]) for o in outs]))
    return fail + float(error_weight) * float(np.mean([run_error(o) for o in outs]))


def arrays(outs: Sequence[Mapping[str, Any]], ps: Sequence[Perturbation]
           ) -> dict[str, np.ndarray]:
    """Per run: its perturbation along every axis (S, len(AXES)), success, errors."""
    return {
        "axis_value": np.array([[p.axis_values()[a] for a in AXES] for p in ps], float),
        "success": np.array([bool(o["success"]) for o in outs]),
        "position_error_max": np.array([float(o["position_error_max"]) for o in outs]),
        "orientation_error_max_deg": np.array([float(o["orientation_error_max_deg"])
                                               for o in outs]),
        "dropped": np.array([bool(o["dropped"]) for o in outs]),
    }


def runs_record(outs: Sequence[Mapping[str, Any]], ps: Sequence[Perturbation]
                ) -> dict[str, list]:
    """Each run's perturbation (one figure per axis), verdict and cause, and the drives' peak
    torque (N m) and speed (rad/s) per coordinate where the run went, for a JSON file."""
    return {"runs": [{"perturbation": p.axis_values(), "success": o["success"],
                      "cause": o["cause"],
                      **{k: o[k] for k in ("torque_peak", "speed_peak") if k in o}}
                     for p, o in zip(ps, outs)]}


def summary(outs: Sequence[Mapping[str, Any]], prefix: str = "") -> dict[str, Any]:
    """Success rate, error percentiles (p50, p90, max) and the count of each failure
    cause."""
    pos = np.array([float(o["position_error_max"]) for o in outs])
    rot = np.array([float(o["orientation_error_max_deg"]) for o in outs])
    out: dict[str, Any] = {
        "samples": len(outs),
        "success_rate": float(np.mean([bool(o["success"]) for o in outs])),
        "failures": int(sum(not o["success"] for o in outs)),
    }
    for name, v, unit in (("position_error", pos, ""), ("orientation_error", rot, "_deg")):
        v = np.where(np.isfinite(v), v, np.inf)
        for q in (50, 90):
            # "higher": a run without figures (inf) is not interpolated into a number
            out[f"{name}_p{q}{unit}"] = float(np.percentile(v, q, method="higher"))
        out[f"{name}_max{unit}"] = float(v.max())
    causes = [cause_of(o["cause"]) for o in outs if not o["success"]]
    out.update({f"failed_{c.replace(' ', '_').replace('-', '_')}": causes.count(c)
                for c in CAUSES})
    return {f"{prefix}{k}": v for k, v in out.items()}
