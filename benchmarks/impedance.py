"""Wimböck et al.'s experiments reproduced in simulation: the rotation step (A), the
translation step (B) and a finger lifted off during the hold, on the DLR Hand II with the ball
of their paper, under the object impedance controller with their Table I gains. Prints the
measured response beside the second-order prediction and the paper's reported figures.

    .venv/bin/python benchmarks/impedance.py [profile=ci] [overrides ...]
"""
from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from _args import run_quiet, tasks_profile_overrides  # noqa: E402

LIFT = ("stage.simulate.object_impedance.step=null",
        "stage.simulate.object_impedance.lift={finger: 2, start: 0.2, end: 0.7, "
        "distance: 0.02}")


def metrics(out: Path, profile: str, task: str, *extra: str) -> dict:
    _, res = run_quiet([f"task={task}", f"profile={profile}", f"paths.outputs={out}",
                        "progress=false", *extra])
    rec = res.records["simulate"]
    path = Path(rec.path) if rec.path else None
    if path is None or not (path / "metrics.json").exists():
        raise SystemExit(f"{task}: simulate {rec.state}: {rec.reason}")
    return json.loads((path / "metrics.json").read_text())


def main(argv: list[str]) -> None:
    _, profile, extra = tasks_profile_overrides(argv)
    out = Path(tempfile.mkdtemp(prefix="bench-impedance-"))
    a = metrics(out, profile, "impedance_rotation_step", *extra)
    b = metrics(out, profile, "impedance_translation_step", *extra)
    lift = metrics(out, profile, "impedance_rotation_step", *LIFT, *extra)
    rows = [
        ("commanded step", f"{a['step_target']:.2f} rad", f"{b['step_target'] * 1e3:.0f} mm",
         "0.6 rad / 60 mm"),
        ("overshoot (measured)", f"{100 * a['step_overshoot']:.1f} %",
         f"{100 * b['step_overshoot']:.1f} %", "figures only"),
        ("overshoot (2nd order, xi)", f"{100 * a['step_overshoot_predicted']:.1f} %",
         f"{100 * b['step_overshoot_predicted']:.1f} %", "4.6 % for xi = 0.7"),
        ("settling time, 5 % (measured)", f"{a['step_settling_time']:.3f} s",
         f"{b['step_settling_time']:.3f} s", "figures only"),
        ("settling time (2nd order)", f"{a['step_settling_time_predicted']:.3f} s",
         f"{b['step_settling_time_predicted']:.3f} s", ""),
        ("natural frequency", f"{a['step_natural_frequency']:.1f} rad/s",
         f"{b['step_natural_frequency']:.1f} rad/s", ""),
        ("final error", f"{100 * a['step_final_error']:.2f} %",
         f"{100 * b['step_final_error']:.2f} %", ""),
        ("residual at the end", f"|m_O| {a['step_m_O_final']:.3f} N m",
         f"|f_O| {b['step_f_O_final']:.2f} N", "< 0.06 N m (A), 4.6 N (B), joint friction"),
        ("coupling during the step", f"|df_O| {a['step_f_O_change_max']:.1f} N",
         f"|dm_O| {b['step_m_O_change_max']:.2f} N m", "about 2 N (A), 0.5 N m (B)"),
        ("object dropped", str(a["dropped"]), str(b["dropped"]), ""),
        ("peak torque / limit", f"{a['torque_ratio_max']:.2f}", f"{b['torque_ratio_max']:.2f}",
         ""),
    ]
    print(f"profile={profile}; DLR Hand II, ball 0.11 m / 0.1 kg, Table I gains")
    print(f"{'measure':<31} {'A: rotation':>22} {'B: translation':>22}   Wimböck et al.")
    for name, x, y, paper in rows:
        print(f"{name:<31} {x:>22} {y:>22}   {paper}")
    print()
    print("finger lift (the middle finger 20 mm off from 0.2 s to 0.7 s, no step):")
    print(f"  object off its start by at most {1e3 * lift['position_error_max']:.1f} mm and "
          f"{lift['orientation_error_max_deg']:.1f} deg (bar: 10 mm); dropped "
          f"{lift['dropped']}; success {lift['success']}")
    print(f"  real-time factor {a['real_time_factor']:.2f} (A), {b['real_time_factor']:.2f} (B)")


if __name__ == "__main__":
    t0 = time.perf_counter()
    main(sys.argv[1:])
    print(f"total {time.perf_counter() - t0:.1f} s")
