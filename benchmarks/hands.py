"""Hand kinematics speed: batched numpy forward kinematics and fingertip Jacobians against a
pinocchio loop over the same configurations (Karlsruhe hand). Prints a table.

    .venv/bin/python benchmarks/hands.py [configurations]
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from omegaconf import OmegaConf  # noqa: E402

from pipeline.paths import CONF_DIR  # noqa: E402
from stages.lib.hands.export import pinocchio_model  # noqa: E402
from stages.lib.hands.kinematics import finger_fk, point_jacobian  # noqa: E402
from stages.lib.hands.reference import load  # noqa: E402


def main(n: int) -> None:
    import pinocchio as pin

    hand = load(OmegaConf.to_container(OmegaConf.load(CONF_DIR / "hand" / "karlsruhe.yaml")))
    rng = np.random.default_rng(0)
    Q = hand.q_min + (hand.q_max - hand.q_min) * rng.uniform(size=(n, hand.nq))
    t0 = time.perf_counter()
    tips, jacs = [], []
    for f, s in zip(hand.fingers, hand.q_slices()):
        st = finger_fk(f, Q[:, s])
        tips.append(st.tip)
        jacs.append(point_jacobian(st, st.tip, f))
    t_np = time.perf_counter() - t0
    model = pinocchio_model(hand)
    data = model.createData()
    fids = [model.getFrameId(f"{f.name}_tip") for f in hand.fingers]
    t0 = time.perf_counter()
    for q in Q:
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        for fid in fids:
            pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
    t_pin = time.perf_counter() - t0
    print(f"{n} configurations of the Karlsruhe hand (3 fingers x 3 joints): "
          "fingertip positions and Jacobians")
    print(f"{'method':<36} {'seconds':>9} {'us / configuration':>20}")
    print(f"{'batched numpy (stages.lib.hands)':<36} {t_np:9.4f} {1e6 * t_np / n:20.2f}")
    print(f"{'pinocchio, one call per config':<36} {t_pin:9.4f} {1e6 * t_pin / n:20.2f}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 10000)
