"""What the run report shows first (``pipeline.summary``): did the design work, what the hand
is, and pictures of it at work. Read from the run's stage folders and records only."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

#: (stage, metric, label) shown as key figures where the run has them
KEY_FIGURES = (
    ("whole_hand", "torque_ratio_max", "largest joint torque over its limit (plan)"),
    ("grasp_quality", "epsilon_min", "smallest epsilon over the plan"),
    ("simulate", "position_error_max", "largest object position error, simulated (m)"),
    ("simulate", "orientation_error_max_deg", "largest object orientation error, simulated (deg)"),
    ("fabricate", "mass_with_servos", "mass printed, with hardware and servos (kg)"),
)


def _metrics(manifest: dict, stage: str) -> dict[str, Any]:
    rec = (manifest.get("stages") or {}).get(stage) or {}
    return dict(rec.get("metrics") or {}) if rec.get("state") in ("computed", "cached") else {}


def _hand(run_dir: Path) -> tuple[dict[str, Any], float | None] | None:
    """The hand's morphology and its mass (kg: the URDF's links, palm included)."""
    for stage in ("whole_hand", "synthesis", "reference_hand", "shared_hand"):
        path = run_dir / stage / "morphology.json"
        if path.is_file():
            return json.loads(path.read_text()), _urdf_mass(run_dir / stage / "hand.urdf")
    return None


def _urdf_mass(path: Path) -> float | None:
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError):
        return None
    masses = [float(m.get("value", "nan")) for m in root.iter("mass")]
    return float(sum(masses)) if masses else None


def run_summary(run_dir: Path, manifest: dict) -> dict[str, Any]:
    """``{"rows": [[label, value], ...], "pictures": [{"src", "alt", "caption"}]}``: the
    verdicts, the hand, the key figures, and the rendered run where simulate made one."""
    rows: list[list[Any]] = []
    sim = _metrics(manifest, "simulate")
    if "success" in sim:
        rows.append(["simulated run, nominal", "success" if sim["success"] else
                     f"falls short: {sim.get('cause', '')}"])
    if "success_rate" in sim:
        n = sim.get("perturbed_samples") or sim.get("samples")
        rate = f"{100.0 * float(sim['success_rate']):.0f} %"
        rows.append(["simulated runs, perturbed", rate + (f" of {n} draws" if n else "")])
    found = _hand(run_dir)
    if found is not None:
        hand, mass = found
        fingers = hand.get("fingers") or []
        joints = [len(f.get("axes") or []) for f in fingers]
        rows.append(["hand", f"{hand.get('name', '')}: {len(fingers)} fingers, joints "
                     + " + ".join(str(j) for j in joints) + f" = {sum(joints)}"])
        lengths = [sum(f.get("lengths") or []) for f in fingers]
        if lengths:
            rows.append(["longest finger (m)", max(lengths)])
        if mass is not None:
            rows.append(["hand's mass, its links and palm (kg)", mass])
    for stage, metric, label in KEY_FIGURES:
        m = _metrics(manifest, stage)
        if metric in m:
            rows.append([label, m[metric]])
    pictures = []
    for name, alt, caption in (("render.png", "the hand holding the object", "the hand "
                                "holding the object, halfway through the simulated run"),
                               ("run.webp", "the simulated run", "the simulated run, in real "
                                "time (MuJoCo's renderer)")):
        if (run_dir / "simulate" / name).is_file():
            pictures.append({"src": f"simulate/{name}", "alt": alt, "caption": caption})
    return {"rows": rows, "pictures": pictures}
