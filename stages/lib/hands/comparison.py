"""What the hand comparison (``python -m pipeline.compare``) shows of one run of a task with
one hand: the hand's size (fingers, joints per finger, total link length, mass from its
exported URDF through pinocchio), what the plan asks of it (peak joint torque over its limit,
epsilon along the motion, slip), whether the whole-hand plan is valid and the simulation
succeeds, and where the hand cannot do the task, the stage that says so and why."""
from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from stages.lib.hands.morphology import Hand

#: the stages that provide a hand, in the order a run has them
PROVIDERS = ("synthesis", "reference_hand")
#: a row's figures, in the page's order
ROW = ("fingers", "joints_total", "joints_per_finger", "link_length_total", "mass",
       "peak_torque_ratio", "epsilon_min", "epsilon_mean", "frames_without_force_closure",
       "slip_total", "whole_hand_valid", "simulated_success")
#: how the comparison page names each figure of a row
LABELS = {"fingers": "fingers", "joints_total": "joints", "joints_per_finger": "joints per finger",
          "link_length_total": "total link length (m)", "mass": "mass (kg, URDF)",
          "peak_torque_ratio": "peak joint torque / limit",
          "epsilon_min": "epsilon along the motion, least", "epsilon_mean": "epsilon, mean",
          "frames_without_force_closure": "frames without force closure",
          "slip_total": "slip, total (m)", "whole_hand_valid": "whole-hand plan valid",
          "simulated_success": "simulation succeeds"}


def hand_mass(urdf: Path) -> float:
    """The sum of the URDF's link masses, as pinocchio reads them."""
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(urdf))
    # the root link's mass sits on the universe joint's inertia
    return float(sum(inertia.mass for inertia in model.inertias))


def _urdf(folders: list[Path], hand: Hand) -> Path:
    for f in folders:
        if (f / "hand.urdf").is_file():
            return f / "hand.urdf"
    from stages.lib.hands.export import write

    return write(hand, Path(tempfile.mkdtemp(prefix="compare-hand-")))["urdf"]


def size(hand: Hand, folders: list[Path]) -> dict[str, Any]:
    """The hand's fingers, joints per finger, total link length and URDF mass."""
    return {"fingers": len(hand.fingers), "joints_total": int(hand.nq),
            "joints_per_finger": [int(f.dof) for f in hand.fingers],
            "link_length_total": float(sum(f.lengths.sum() for f in hand.fingers)),
            "mass": hand_mass(_urdf(folders, hand))}


def unrun(hand_cfg: dict[str, Any]) -> dict[str, Any]:
    """The row of a reference hand that never ran (its config refused for the task): its
    size from its config, the rest unknown."""
    from stages.lib.hands.reference import load

    row = {k: None for k in ROW}
    if hand_cfg.get("kind") == "reference":
        row.update(size(load(hand_cfg), []))
    return row


def figures(run: Any) -> dict[str, Any]:
    """The comparison's row for a run (``pipeline.api.Run``) and its epsilon series: keys
    ``row`` (flat figures, None where the run has none), ``epsilon`` ({t, epsilon}, or None)
    and ``reason`` (why the hand falls short, "" where it does not)."""
    st = run.stages
    provider = next((st[n] for n in PROVIDERS if n in st), None)
    row: dict[str, Any] = {k: None for k in ROW}
    folders = [s.path for s in (st.get("whole_hand"), provider)
               if s is not None and s.path is not None]
    morph = next((f / "morphology.json" for f in folders if (f / "morphology.json").is_file()),
                 None)
    if morph is not None:
        row.update(size(Hand.from_dict(json.loads(morph.read_text())), folders))
    wh = st.get("whole_hand")
    if wh is not None and wh.metrics:
        row["whole_hand_valid"] = bool(wh.ok and wh.metrics.get("valid", True))
        row["slip_total"] = wh.metrics.get("sliding_total")
        row["peak_torque_ratio"] = wh.metrics.get("torque_ratio_max")
    gq = st.get("grasp_quality")
    series = None
    if gq is not None and gq.ok:
        row.update(epsilon_min=gq.metrics.get("epsilon_min"),
                   frames_without_force_closure=gq.metrics.get("frames_without_force_closure"),
                   peak_torque_ratio=gq.metrics.get("peak_torque_ratio",
                                                    row["peak_torque_ratio"]))
        a = gq.arrays()
        if "epsilon_l1" in a:
            row["epsilon_mean"] = float(np.mean(a["epsilon_l1"]))
            series = {"t": a["t"], "epsilon": a["epsilon_l1"]}
    sim = st.get("simulate")
    if sim is not None and sim.ok:
        row["simulated_success"] = bool(sim.metrics.get("success"))
    # the stage that failed, not the ones it left skipped
    failed = [n for n, s in st.items() if s.state == "failed"] or \
        [n for n, s in st.items() if not s.ok]
    reason = f"{failed[0]}: {st[failed[0]].reason or st[failed[0]].status}" if failed else ""
    if not reason and sim is not None and sim.ok and not sim.metrics.get("success"):
        reason = f"simulate: {sim.metrics.get('cause') or 'the run fails'}"
    return {"row": row, "epsilon": series, "reason": reason}


def epsilon_figure(out: Path, series: dict[str, dict | None], title: str) -> None:
    """Epsilon (pyramid L1) along the motion, one line per hand that got that far."""
    from stages.lib.viz.axes3d import pyplot

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for name, s in series.items():
        if s is not None:
            ax.plot(s["t"], s["epsilon"], label=name)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("epsilon (L1, 8-edge pyramid)")
    ax.set_title(title, fontsize=10)
    if any(s is not None for s in series.values()):
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
