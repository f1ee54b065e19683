"""Whole-hand plans per task under a profile (default ci): seconds, and how executable each
plan is (DESIGN 11), recomputed from its artifact and hand.urdf by tests/physics.py
(pinocchio FK, coal at eight points between frames), not by the stage.

    .venv/bin/python benchmarks/whole_hand.py [tasks=a,b] [profile=ci] [hand=designed]
                                              [overrides ...]

Runs the DAG up to whole_hand in a temporary outputs directory and prints one row per task:
the hand provider's and whole_hand's seconds; the largest joint step (deg), speed and
acceleration against their limits; the worst penetration between frames (mm); the largest
contact angle from the fingertip's axis (deg); tip-to-contact (mm); the largest true sliding
and rolling of one contact over the task (mm); sliding steps and how many are kinetic; and
the stage's verdict (a failed plan's first missed bar). A failed plan's artifact is measured
too.
"""
from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from _args import run_quiet, tasks_profile_overrides  # noqa: E402


def main(argv: list[str]) -> None:
    import numpy as np
    from omegaconf import OmegaConf

    from stages.lib.geometry.shapes import make_shape
    from tests.physics import whole_hand_executability

    tasks, profile, extra = tasks_profile_overrides(argv)
    out = Path(tempfile.mkdtemp(prefix="bench-whole-hand-"))
    print(f"{'task':<27} {'hand s':>6} {'wh s':>5} {'step':>5} {'v':>5} {'a':>5} "
          f"{'pen mm':>6} {'tip°':>5} {'d mm':>5} {'slide':>6} {'roll':>6} {'sl/kin':>6}  "
          f"verdict")
    n_valid = n_rolling = 0
    for t in tasks:
        cfg, res = run_quiet([f"task={t}", f"profile={profile}", f"paths.outputs={out}",
                              "progress=false", *extra])
        provider = res.records.get(str(cfg.hand.stage))
        rec = res.records.get("whole_hand")
        if rec is None or rec.state == "skipped" or not rec.path or not (
                Path(rec.path) / "artifact.npz").is_file():
            why = next((f"{n}: {r.reason}" for n, r in res.records.items()
                        if r.state == "failed"), "not run")
            print(f"{t:<27} {provider.seconds if provider else 0:6.1f} {'-':>5}  {why}")
            continue
        entry = Path(rec.path)
        a = dict(np.load(entry / "artifact.npz", allow_pickle=False))
        meta = json.loads((entry / "meta.json").read_text())
        shape = make_shape(OmegaConf.to_container(cfg.object, resolve=True))
        table = float(cfg.task.table.height) if cfg.task.get("table") is not None else None
        e = whole_hand_executability(entry, a, meta, shape, table)
        ok = rec.state in ("computed", "cached")
        slide = max(e["sliding_per_contact"], default=0.0)
        n_valid += ok
        n_rolling += ok and slide < 10e-3
        print(f"{t:<27} {provider.seconds:6.1f} {rec.seconds:5.1f} "
              f"{e['joint_step_max_deg']:5.1f} {e['joint_speed_ratio_max']:5.2f} "
              f"{e['joint_accel_ratio_max']:5.2f} {1e3 * e['subframe_penetration_max']:6.2f} "
              f"{e['tip_angle_max_deg']:5.0f} {1e3 * e['tip_contact_distance_max']:5.2f} "
              f"{1e3 * slide:6.1f} {1e3 * max(e['rolling_per_contact'], default=0.0):6.1f} "
              f"{e['finger_slides']:>3}/{e['finger_slides_kinetic']:<2}  "
              f"{'valid' if ok else rec.reason.replace('whole-hand plan falls short: ', '')}")
    print(f"{n_valid} of {len(tasks)} whole-hand plans valid, {n_rolling} of them rolling "
          f"(true sliding under 10 mm per contact), profile={profile}")


if __name__ == "__main__":
    t0 = time.perf_counter()
    main(sys.argv[1:])
    print(f"total {time.perf_counter() - t0:.1f} s")
