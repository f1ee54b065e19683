"""Penetration queries per pair kind: coal one pair at a time (collision.query) against the
batched closed forms of collision.contacts, the microseconds per pair and how far apart the
two answers are (mm). Random poses in a 10 cm cube about the second body, capsules and spheres of finger size; a
capsule whose axis enters the box is answered by coal, as collision.contacts does.

    .venv/bin/python benchmarks/collision.py [pairs=2000]
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def main(argv: list[str]) -> None:
    from stages.lib.geometry import so3
    from stages.lib.hands import collision as col

    M = 2000
    for a in argv:
        if a.startswith("pairs="):
            M = int(a[6:])
    rng = np.random.default_rng(0)
    link = col.capsule_x(0.006, 0.04)[0]
    kinds = {
        "capsule-capsule": (link, link),
        "sphere-capsule": (col.sphere(0.008), link),
        "capsule-halfspace": (link, col.halfspace([0, 0, 1.0], 0.0)),
        "capsule-box": (link, col.box([0.03, 0.02, 0.025])),
        "sphere-box": (col.sphere(0.008), col.box([0.03, 0.02, 0.025])),
    }
    print(f"{'pair':<20}{'coal us':>10}{'closed us':>11}{'speed-up':>10}{'max diff mm':>13}")
    for name, (g1, g2) in kinds.items():
        R1 = so3.to_matrix(so3.normalize(rng.normal(size=(M, 4))))
        R2 = so3.to_matrix(so3.normalize(rng.normal(size=(M, 4))))
        if name.endswith("halfspace"):
            R2 = np.broadcast_to(np.eye(3), (M, 3, 3))
        P1, P2 = rng.uniform(-0.05, 0.05, (M, 3)), rng.uniform(-0.005, 0.005, (M, 3))
        col.contacts(g1, R1[:8], P1[:8], g2, R2[:8], P2[:8])  # warm-up
        t0 = time.perf_counter()
        ref = np.array([col.query(g1, col.transform(R1[m], P1[m]), g2,
                                  col.transform(R2[m], P2[m])).penetration
                        for m in range(M)])
        t1 = time.perf_counter()
        got = col.contacts(g1, R1, P1, g2, R2, P2).penetration
        t2 = time.perf_counter()
        print(f"{name:<20}{(t1 - t0) / M * 1e6:>10.1f}{(t2 - t1) / M * 1e6:>11.2f}"
              f"{(t1 - t0) / max(t2 - t1, 1e-12):>10.0f}"
              f"{np.abs(got - ref).max() * 1e3:>13.2e}")


if __name__ == "__main__":
    main(sys.argv[1:])
