"""Every catalogue task's whole-hand plan run in MuJoCo (the ``simulate`` stage), per
controller: success, the object's errors against the plan, drops, torque saturation, the
cause of each failure, the success rate over the stage's perturbed draws, and two real-time
factors: the trial's (simulated seconds over the wall time of the closed loop, controller
and records included) and MuJoCo's stepping alone of the same scene (the trial's recorded
torques replayed, nothing else computed).

    .venv/bin/python benchmarks/simulate.py [tasks=a,b] [profile=ci]
                                            [controllers=track,object_impedance] [overrides ...]

Runs the DAG in a temporary outputs directory (the stages before ``simulate`` are shared by
the controllers through the cache) and prints one table per controller. The count at the end
is over the tasks run with the designed hand; a task that asks for a reference hand (Wimböck
et al.'s experiments on the DLR Hand II) is listed with its hand.
"""
from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from _args import run_quiet, tasks_profile_overrides  # noqa: E402


def stepping_rtf(cfg, whole_hand: Path, sim_dir: Path) -> float:
    """MuJoCo's own real-time factor on the trial's scene: its recorded torques (held
    between records) replayed from the same start, timed over mj_step alone."""
    import mujoco
    import numpy as np
    from omegaconf import OmegaConf

    from pipeline.cache import Entry
    from stages.lib.physics.trial import Setup, scene_for

    c = OmegaConf.to_container(cfg, resolve=True)
    entry = Entry("whole_hand", whole_hand.name, whole_hand)
    setup = Setup.from_entry(c["task"], c["object"], c["stage"]["simulate"], entry)
    _, scene = scene_for(setup)
    with np.load(sim_dir / "artifact.npz") as z:
        t, tau = z["t"], z["joint_torque"]
    m, d = scene.model, scene.data
    steps = int(round((t[-1] - t[0] + float(c["stage"]["simulate"]["settle"]))
                      / m.opt.timestep))
    k = np.minimum(np.arange(steps) * len(t) // max(steps, 1), len(t) - 1)
    t0 = time.perf_counter()
    for i in range(steps):
        d.ctrl[scene.actuators] = tau[k[i]]
        mujoco.mj_step(m, d)
    return steps * m.opt.timestep / (time.perf_counter() - t0)


def main(argv: list[str]) -> None:
    controllers = ["track", "object_impedance"]
    rest = []
    for a in argv:
        if a.startswith("controllers="):
            controllers = [c for c in a[12:].strip("[]").split(",") if c]
        else:
            rest.append(a)
    tasks, profile, extra = tasks_profile_overrides(rest)
    out = Path(tempfile.mkdtemp(prefix="bench-simulate-"))
    for ctl in controllers:
        print(f"controller={ctl}, profile={profile}")
        print(f"{'task':<27} {'ok':>3} {'pos max':>8} {'final':>6} {'rot max':>8} {'final':>6} "
              f"{'drop':>5} {'sat':>5} {'rate':>5} {'rtf':>5} {'mj':>5}  cause")
        n = total = 0
        rtfs, mj = [], []
        for t in tasks:
            cfg, res = run_quiet([f"task={t}", f"profile={profile}", f"paths.outputs={out}",
                                  "progress=false", f"stage.simulate.controller={ctl}",
                                  *extra])
            rec = res.records.get("simulate")
            designed = cfg.hand.kind == "designed"
            total += designed
            if rec is None or rec.state == "skipped" or not rec.path:
                why = next((f"{k}: {r.reason}" for k, r in res.records.items()
                            if r.state == "failed"), "not run")
                print(f"{t:<27} {'-':>3}  {why}")
                continue
            m = json.loads((Path(rec.path) / "metrics.json").read_text())
            n += designed and bool(m["success"])
            rtfs.append(m["real_time_factor"])
            mj.append(stepping_rtf(cfg, Path(res.records["whole_hand"].path), Path(rec.path)))
            name = t if designed else f"{t} ({cfg.hand.name})"
            print(f"{name:<27} {'yes' if m['success'] else 'no':>3} "
                  f"{1e3 * m['position_error_max']:6.1f}mm {1e3 * m['position_error_final']:6.1f} "
                  f"{m['orientation_error_max_deg']:7.1f}° "
                  f"{m['orientation_error_final_deg']:6.1f} {str(m['dropped'])[0]:>5} "
                  f"{m['torque_saturated_fraction']:5.2f} {m.get('success_rate', float('nan')):5.2f} "
                  f"{m['real_time_factor']:5.1f} {mj[-1]:5.1f}  {m['cause']}")
        print(f"{n} of {total} designed-hand tasks succeed in simulation under {ctl}")
        if rtfs:
            import numpy as np

            print(f"real-time factor, median: trial {np.median(rtfs):.2f}, MuJoCo stepping "
                  f"alone {np.median(mj):.2f} (one process)\n")


if __name__ == "__main__":
    t0 = time.perf_counter()
    main(sys.argv[1:])
    print(f"total {time.perf_counter() - t0:.1f} s")
