"""How executable each floating plan is (DESIGN 11), measured from its artifact alone.

    .venv/bin/python benchmarks/executability.py [tasks=a,b] [profile=ci] [overrides ...]

Runs the DAG up to floating in a temporary outputs directory and prints one row per task,
every figure recomputed from ``artifact.npz`` and ``meta.json`` by tests/physics.py (finite
differences of the saved poses and contacts, not the stage's own metrics): the worst
deviation from the commanded path (mm, deg) and its frame, the largest rotation per step
beyond twice the commanded one plus 1 deg, Newton-Euler residuals relative to the weight,
the fastest active hand contact over the object (mm/s) and its reversals over 0.5 mm, the
sliding steps of table contacts and how many are Coulomb-consistent, the table's largest
friction power on the object (W), and whether all bars hold.
"""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from _args import run_quiet, tasks_profile_overrides  # noqa: E402


def main(argv: list[str]) -> None:
    from omegaconf import OmegaConf

    from stages.lib.geometry.shapes import make_shape
    from tests.physics import floating_executability

    tasks, profile, extra = tasks_profile_overrides(argv)
    out = Path(tempfile.mkdtemp(prefix="bench-executability-"))
    print(f"{'task':<27} {'path mm':>7} {'deg':>6} {'@':>3} {'step+':>6} {'F rel':>8} "
          f"{'M rel':>8} {'v mm/s':>7} {'rev':>4} {'slides':>6} {'kin':>4} {'P W':>8}  ok")
    n_ok = 0
    for t in tasks:
        cfg, res = run_quiet([f"task={t}", f"profile={profile}", f"paths.outputs={out}",
                              "progress=false", "until=floating", *extra])
        rec = res.records.get("floating")
        if rec is None or rec.state not in ("computed", "cached"):
            print(f"{t:<27} failed: {rec.reason if rec else 'not run'}")
            continue
        entry = Path(rec.path)
        import json

        import numpy as np

        a = dict(np.load(entry / "artifact.npz", allow_pickle=False))
        meta = json.loads((entry / "meta.json").read_text())
        shape = make_shape(OmegaConf.to_container(cfg.object, resolve=True))
        e = floating_executability(a, meta, shape)
        n_ok += e["executable"]
        frame = e["path_position_frame"] if e["path_position_max"] > 2e-3 \
            else e["path_rotation_frame"]
        print(f"{t:<27} {1e3 * e['path_position_max']:7.1f} {e['path_rotation_max_deg']:6.1f} "
              f"{frame:>3} {e['step_rotation_excess_deg']:6.1f} {e['balance_force_rel']:8.1e} "
              f"{e['balance_torque_rel']:8.1e} {1e3 * e['contact_speed_max']:7.0f} "
              f"{e['contact_reversals']:>4} {e['table_slides']:>6} "
              f"{e['table_slides_kinetic']:>4} {e['table_power_max']:8.1e}  "
              f"{'yes' if e['executable'] else 'no'}")
    print(f"{n_ok} of {len(tasks)} floating plans executable (profile={profile})")


if __name__ == "__main__":
    main(sys.argv[1:])
