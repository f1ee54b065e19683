"""Grasp-quality timings and 002's own method against our conic solution.

    .venv/bin/python benchmarks/grasp_quality.py [frames=200]

1. Per-frame time of the analysis for 4 contacts with an 8-edge pyramid, the grasp-force
   optimisation included: the stage's programme (Clarabel's standard form, one solver whose
   data is updated each frame), against the same analysis building its cvxpy problem anew
   every frame (and against cvxpy's parametrised re-solve). The
   frames are a four-finger grasp of a sphere drifting over the frames, with a random hand
   Jacobian and torque limits.
2. On the egg grasp of the Karlsruhe hand (egg_rotate, first frame of its whole-hand plan,
   computed in a temporary directory): 002's method, Hooke-Jeeves on the internal forces
   lambda maximising the smallest constraint distance (002 section 4.1; reimplemented here
   only), against our linear programme (the same pyramid constraints) and our exact-cone
   programme: margin reached and time.
"""
from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from _args import run_quiet  # noqa: E402
from stages.grasp_quality.analysis import FrameAnalysis, HandFrames, balance_matrix  # noqa: E402
from stages.grasp_quality.forces import GraspForces, GraspForcesModel  # noqa: E402
from stages.lib.geometry.so3 import tangent_basis  # noqa: E402

PARAMS = {"edges": 8, "exact_tol": 1e-3, "linf_hull": False, "cone": "exact",
          "max_normal_force": 10.0}


class _FixedJacobian:
    """A stand-in for HandFrames: the same J^T every frame."""

    def __init__(self, A: np.ndarray) -> None:
        self.A = A
        self.hand = type("H", (), {"nq": A.shape[0]})()

    def torque_map(self, t: int, N: int) -> np.ndarray:
        return self.A


def synthetic_frames(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    base = np.array([[1, 1, -0.3], [1, -1, -0.3], [-1, 0.2, -0.3], [0, 0, 1.0]])
    base /= np.linalg.norm(base, axis=1, keepdims=True)
    for k in range(n):
        d = base + 0.05 * np.sin(0.1 * k + np.arange(12).reshape(4, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        yield 0.04 * d, -d, np.array([0, 0, 0.98, 0, 0, 0]) + 0.01 * rng.normal(size=6)


def per_frame(frames: int) -> None:
    rng = np.random.default_rng(1)
    A = rng.normal(size=(12, 12)) * 0.03
    tau = np.full(12, 0.5)
    mu = np.full(4, 0.6)
    an = FrameAnalysis(4, mu, 0.04, PARAMS, _FixedJacobian(A), 1.0)
    act = np.ones(4, dtype=bool)
    c = np.zeros(3)
    t_core, t_full, t_rebuild, t_dpp, t_ours = [], [], [], [], []
    data = list(synthetic_frames(frames))
    dpp = GraspForcesModel(4, mu, 10.0, 12, "exact")
    ours = GraspForces(4, mu, 10.0, 12, "exact")
    P0, n0, w0 = data[0]
    dpp.solve(balance_matrix(P0, c), w0, n0, act, A, -tau, tau)  # compile once
    # Each variant runs frame after frame, as the stage runs it, in blocks of ten frames that
    # alternate between ours and the rebuilt cvxpy analysis: both then see the same spells
    # of a shared machine's noise, and their ratio holds even when the absolute times drift.
    t_whole_rebuild = []
    block = 10
    for b in range(0, frames, block):
        for k in range(b, min(b + block, frames)):
            P, n, w = data[k]
            t0 = time.perf_counter()
            an.quality(P, n, c, act, exact=False)
            an.optimal(k, P, n, c, act, w, -tau, tau)
            t_core.append(time.perf_counter() - t0)
        for k in range(b, min(b + block, frames), 2):  # every other frame: it is slow
            P, n, w = data[k]
            t0 = time.perf_counter()
            GraspForcesModel(4, mu, 10.0, 12, "exact").solve(balance_matrix(P, c), w, n, act,
                                                             A, -tau, tau)
            t1 = time.perf_counter()
            an.quality(P, n, c, act, exact=False)
            t_rebuild.append(t1 - t0)
            t_whole_rebuild.append(time.perf_counter() - t0)
    for k, (P, n, w) in enumerate(data):
        t0 = time.perf_counter()
        an.quality(P, n, c, act, exact=True)
        an.optimal(k, P, n, c, act, w, -tau, tau)
        t_full.append(time.perf_counter() - t0)
    for P, n, w in data:
        G = balance_matrix(P, c)
        t0 = time.perf_counter()
        ours.solve(G, w, n, act, A, -tau, tau)
        t1 = time.perf_counter()
        dpp.solve(G, w, n, act, A, -tau, tau)
        t_ours.append(t1 - t0)
        t_dpp.append(time.perf_counter() - t1)
    core, full, reb, dp, our, whole_reb = (
        1e3 * np.median(x) for x in (t_core, t_full, t_rebuild, t_dpp, t_ours,
                                     t_whole_rebuild))
    print(f"per frame, 4 contacts, m = 8, {frames} frames (median ms)")
    print(f"  {'analysis: L1 wrench space + grasp forces (exact cones) + torques':<66} "
          f"{core:8.2f}")
    print(f"  {'  the same plus the L-inf and exact-cone epsilons':<66} {full:8.2f}")
    print(f"  {'grasp forces: Clarabel standard form (the stage)':<66} {our:8.2f}")
    print(f"  {'grasp forces: cvxpy with parameters (DPP), re-solved':<66} {dp:8.2f}")
    print(f"  {'grasp forces: cvxpy problem rebuilt every frame':<66} {reb:8.2f}")
    print(f"  {'analysis as in the first row, its force programme rebuilt in cvxpy':<66} "
          f"{whole_reb:8.2f}")
    print(f"  whole analysis, rebuilt cvxpy / ours: {whole_reb / core:.1f}x; "
          f"rebuilt cvxpy alone / whole analysis: {reb / core:.1f}x; "
          f"force solve, rebuilt / ours: {reb / our:.1f}x")


def egg_frame():
    out = tempfile.mkdtemp(prefix="bench-grasp-")
    _, res = run_quiet(["task=egg_rotate", "hand=karlsruhe", "profile=ci",
                        f"paths.outputs={out}", "until=whole_hand", "progress=false"])
    rec = res.records["whole_hand"]
    if rec.state not in ("computed", "cached"):
        raise SystemExit(f"egg_rotate on the Karlsruhe hand: {rec.reason}")
    entry = Path(rec.path)
    a = dict(np.load(entry / "artifact.npz"))
    meta = json.loads((entry / "meta.json").read_text())
    return a, meta, entry


def hooke_jeeves(f, x0: np.ndarray, step: float, tol: float, shrink: float = 0.5,
                 max_evals: int = 200000) -> tuple[np.ndarray, float, int]:
    """Maximise f (002 section 4.1): exploratory moves of +-step along each coordinate from
    the base point, a pattern move while they improve, the step shrunk when none does."""
    evals = 0

    def explore(x, fx, h):
        nonlocal evals
        x = x.copy()
        for i in range(len(x)):
            for d in (h, -h):
                y = x.copy()
                y[i] += d
                fy = f(y)
                evals += 1
                if fy > fx:
                    x, fx = y, fy
                    break
        return x, fx

    base, fb = x0.copy(), f(x0)
    h = step
    while h > tol and evals < max_evals:
        x, fx = explore(base, fb, h)
        if fx > fb:
            while fx > fb and evals < max_evals:  # pattern moves
                prev, fb = base, fx
                base = x
                x, fx = explore(base + (base - prev), f(base + (base - prev)), h)
                evals += 1
        else:
            h *= shrink
    return base, fb, evals


def egg_comparison() -> None:
    a, meta, entry = egg_frame()
    morph = json.loads((entry / "morphology.json").read_text())
    from stages.lib.geometry import so3
    from stages.lib.hands.morphology import Hand

    hand = HandFrames(Hand.from_dict(morph), so3.to_matrix(np.asarray(morph["base_quat"])),
                      a["q"], a["fingertip_offset_local"], a["finger_of_contact"])
    from stages.grasp_quality.analysis import required_wrenches

    t = 0
    w = required_wrenches(a["t"], a["object_pos"], a["object_quat"], meta["mass"],
                          np.asarray(meta["inertia"]), np.asarray(meta["gravity"]))[t]
    P = a["contact_pos_world"][t]
    n = -a["contact_normal_world"][t]
    c = a["object_pos"][t]
    N = len(P)
    mu = np.asarray(meta["contact_mu"])
    act = a["contact_c"][t] > 0.5
    G = balance_matrix(P, c)
    A = hand.torque_map(t, N)
    tau = hand.hand.tau_max
    fmax = PARAMS["max_normal_force"]
    rows = []
    for cone in ("pyramid", "exact"):
        prog = GraspForces(N, mu, fmax, hand.hand.nq, cone)
        prog.solve(G, w, n, act, A, -tau, tau)  # compile
        t0 = time.perf_counter()
        sol = prog.solve(G, w, n, act, A, -tau, tau)
        rows.append((f"ours, {cone} ({'LP' if cone == 'pyramid' else 'SOCP'}, Clarabel)",
                     sol.margin, time.perf_counter() - t0, "-"))
    # 002: k = k_p + N lambda, constraint distances d_i = (H k - p)_i / |H_i|, the pyramid
    tb = tangent_basis(n)
    t1, t2 = tb[..., 0, :], tb[..., 1, :]
    H, p = [], []
    for i in range(N):
        sl = slice(3 * i, 3 * i + 3)
        mp = mu[i] / np.sqrt(2.0)
        for tk in (t1[i], t2[i]):
            for sgn in (1.0, -1.0):
                row = np.zeros(3 * N)
                row[sl] = mp * n[i] - sgn * tk
                H.append(row / np.linalg.norm(row))
                p.append(0.0)
        row = np.zeros(3 * N)
        row[sl] = -n[i]
        H.append(row)
        p.append(-fmax)
    for j in range(len(tau)):
        nr = np.linalg.norm(A[j])
        if nr > 1e-12:
            H += [-A[j] / nr, A[j] / nr]
            p += [-tau[j] / nr, -tau[j] / nr]
    H, p = np.asarray(H), np.asarray(p)
    kp = np.linalg.pinv(G) @ w
    _, sv, vt = np.linalg.svd(G)
    Nsp = vt[np.sum(sv > 1e-10 * sv[0]):].T

    def d(lam):
        return float(np.min(H @ (kp + Nsp @ lam) - p))

    t0 = time.perf_counter()
    lam, margin, evals = hooke_jeeves(d, np.zeros(Nsp.shape[1]), 1.0, 1e-7)
    rows.append(("002: Hooke-Jeeves on lambda (pyramid)", margin, time.perf_counter() - t0,
                 str(evals)))
    print(f"\nthe egg grasp of the Karlsruhe hand (egg_rotate, frame {t}, {N} contacts, "
          f"{hand.hand.nq} joints, f_max {fmax} N, torque limits {tau[0]} N m)")
    print(f"  {'method':<46} {'margin N':>10} {'ms':>9} {'evals':>8}")
    for name, m, s, e in rows:
        print(f"  {name:<46} {m:10.5f} {1e3 * s:9.2f} {e:>8}")


def main(argv: list[str]) -> None:
    frames = 200
    for a in argv:
        if a.startswith("frames="):
            frames = int(a[7:])
    per_frame(frames)
    egg_comparison()


if __name__ == "__main__":
    main(sys.argv[1:])
