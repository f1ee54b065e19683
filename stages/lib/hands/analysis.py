"""The hand analyses of 003 (Santos hand): optimisation-based inverse kinematics, joint
torques tau = sum_k J_k^T F_k, and fingertip reach envelopes.

003_8709bef79e5a823a.txt: "Find q minimising f_d = sum_i w_i |q_i - q_i^N| subject to
q^L <= q <= q^U and ||p - x^P|| = 0"; "tau = sum_k J_k T_k F_k".
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from stages.lib.hands.kinematics import finger_fk, point_jacobian, tip_point
from stages.lib.hands.morphology import Finger, Hand

#: a target counts as reached within this distance (m)
REACH_TOL = 1e-4


@dataclass
class IKResult:
    q: np.ndarray
    reachable: bool
    distance: float  # left between the fingertip and the target (m)
    objective: float  # sum w |q - q_nominal| at q


def _tip(f: Finger, q: np.ndarray, offset: np.ndarray | None) -> np.ndarray:
    s = finger_fk(f, q[None])
    return (tip_point(s, offset[None]) if offset is not None else s.tip)[0]


def _tip_jac(f: Finger, q: np.ndarray, offset: np.ndarray | None) -> np.ndarray:
    s = finger_fk(f, q[None])
    p = tip_point(s, offset[None]) if offset is not None else s.tip
    return point_jacobian(s, p, f)[0]


def inverse_kinematics(f: Finger, target: Sequence[float], q_nominal: np.ndarray | None = None,
                       weights: np.ndarray | None = None, q0: np.ndarray | None = None,
                       offset: np.ndarray | None = None, starts: int = 8, seed: int = 0
                       ) -> IKResult:
    """The posture nearest to ``q_nominal`` (weighted L1) with the fingertip centre (or the
    fingertip point ``offset``, last-link frame) on ``target``, inside the joint limits.

    First the reach: bounded least squares on the tip error from the nominal posture, ``q0``
    and seeded random starts; if none comes within REACH_TOL the target is unreachable and
    the distance left is returned. Otherwise SLSQP minimises the weighted L1 distance to the
    nominal posture (|x| smoothed as sqrt(x^2 + 1e-10)) with the tip held on the target, from
    every start that reached (the objective has local minima), and the best wins.
    """
    from scipy.optimize import least_squares, minimize

    target = np.asarray(target, dtype=float)
    lo, hi = f.q_min, f.q_max
    qn = np.clip(np.zeros(f.dof) if q_nominal is None else np.asarray(q_nominal, float), lo, hi)
    w = np.ones(f.dof) if weights is None else np.asarray(weights, dtype=float)
    rng = np.random.default_rng(seed)
    cands = [qn] + ([np.clip(q0, lo, hi)] if q0 is not None else [])
    cands += [lo + (hi - lo) * rng.uniform(size=f.dof) for _ in range(starts)]
    reached = []
    best = None
    for c in cands:
        r = least_squares(lambda q: _tip(f, q, offset) - target, c,
                          jac=lambda q: _tip_jac(f, q, offset), bounds=(lo, hi),
                          xtol=1e-14, ftol=1e-14, gtol=1e-14)
        d = float(np.linalg.norm(r.fun))
        if best is None or d < best[1]:
            best = (r.x, d)
        if d <= REACH_TOL:
            reached.append(r.x)

    def obj(q: np.ndarray) -> float:
        return float(np.sum(w * np.sqrt((q - qn) ** 2 + 1e-10)))

    if not reached:
        return IKResult(best[0], False, best[1], obj(best[0]))
    # the weighted L1 objective has local minima: refine from every posture that reaches
    out = None
    for q_start in reached:
        res = minimize(obj, q_start,
                       jac=lambda q: w * (q - qn) / np.sqrt((q - qn) ** 2 + 1e-10),
                       method="SLSQP", bounds=list(zip(lo, hi)),
                       constraints=[{"type": "eq",
                                     "fun": lambda q: _tip(f, q, offset) - target,
                                     "jac": lambda q: _tip_jac(f, q, offset)}],
                       options={"maxiter": 200, "ftol": 1e-12})
        for q in (np.clip(res.x, lo, hi), q_start):
            d = float(np.linalg.norm(_tip(f, q, offset) - target))
            if d <= REACH_TOL and (out is None or obj(q) < out.objective):
                out = IKResult(q, True, d, obj(q))
    return out


def _dls(fin: Finger, target: np.ndarray, q: np.ndarray, iterations: int,
         damping: float, max_step: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """Damped least squares from each start in q (n, dof) towards the tip target (3,), all
    starts in one batch; each stops on its own once within 1e-7 m. The final poses (n, dof)
    and their tip errors (n,)."""
    q = np.array(q, dtype=float, ndmin=2)
    todo = np.arange(len(q))
    eye = damping**2 * np.eye(3)
    for _ in range(iterations):
        st = finger_fk(fin, q[todo])
        e = target - st.tip
        go = ~np.array([ei @ ei < 1e-14 for ei in e])
        if not go.any():
            break
        J = point_jacobian(st, st.tip, fin)[go]
        Jt = J.transpose(0, 2, 1)
        dq = (Jt @ np.linalg.solve(J @ Jt + eye, e[go][..., None]))[..., 0]
        # stay in the linear range
        dq *= np.minimum(1.0, max_step / np.maximum(np.abs(dq).max(axis=1), 1e-12))[:, None]
        todo = todo[go]
        q[todo] = np.clip(q[todo] + dq, fin.q_min, fin.q_max)
    tips = finger_fk(fin, q).tip
    return q, np.array([np.linalg.norm(target - t) for t in tips])


def ik_batch(fin: Finger, target: np.ndarray, starts: np.ndarray, iterations: int = 100,
             damping: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """Damped least squares onto one tip target from each of ``starts`` (n, dof): the poses
    reached (n, dof) and their tip errors (n,)."""
    return _dls(fin, target, starts, iterations, damping)


def track_ik(fin: Finger, targets: np.ndarray, rng: np.random.Generator,
             q_start: np.ndarray | None = None, iterations: int = 60, damping: float = 1e-3,
             restarts: int = 6, guide: np.ndarray | None = None,
             max_travel: float | None = None) -> np.ndarray:
    """Joint coordinates (K, dof) putting the fingertip centre on ``targets`` (K, 3) in turn:
    damped least squares inside the joint limits, each target warm-started from the pose
    before (so the poses follow each other, as a finger must; the first from ``q_start``; with
    a ``guide`` (K, dof), a path of poses the finger should stay near, target k starts from
    the pose before moved as the guide moves);
    where that start stalls, random starts, and of those that reach, the pose nearest the
    previous one is kept (failing all, the nearest miss). With ``max_travel`` (rad), no
    coordinate moves further than that from one target to the next (a finger that cannot
    follow its target falls behind rather than jump)."""
    q = np.zeros((len(targets), fin.dof))
    cur = np.clip(np.zeros(fin.dof) if q_start is None else q_start, fin.q_min, fin.q_max)
    for kk, target in enumerate(targets):
        if guide is not None and kk > 0:
            cur = np.clip(cur + guide[kk] - guide[kk - 1], fin.q_min, fin.q_max)
        best, err = _dls(fin, target, cur, iterations, damping)
        best, err = best[0], err[0]
        if err > REACH_TOL and restarts > 0:
            starts = fin.q_min + (fin.q_max - fin.q_min) * rng.uniform(size=(restarts, fin.dof))
            cand, e = _dls(fin, target, starts, iterations, damping)
            cands = [(err, best)] + list(zip(e, cand))
            reached = [c for e, c in cands if e <= REACH_TOL]
            best = (min(reached, key=lambda c: float(np.abs(c - cur).sum())) if reached
                    else min(cands, key=lambda ec: ec[0])[1])
        if max_travel is not None and kk > 0:
            best = q[kk - 1] + np.clip(best - q[kk - 1], -max_travel, max_travel)
        q[kk] = cur = best
    return q


def joint_torques(hand: Hand, q: np.ndarray, forces: np.ndarray,
                  offsets: np.ndarray | None = None) -> np.ndarray:
    """tau = sum_k J_k^T F_k: the joint torques (B, nq) that balance the forces F_k (B,
    n_fingers, 3; palm frame) which the fingertips apply at their centres (or at ``offsets``,
    last-link frames)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    F = np.asarray(forces, dtype=float).reshape(len(q), len(hand.fingers), 3)
    tau = np.zeros((len(q), hand.nq))
    for j, (f, s) in enumerate(zip(hand.fingers, hand.q_slices())):
        st = finger_fk(f, q[:, s])
        p = tip_point(st, offsets[:, j]) if offsets is not None else st.tip
        tau[:, s] = np.einsum("bak,ba->bk", point_jacobian(st, p, f), F[:, j])
    return tau


@dataclass
class Envelope:
    points: np.ndarray  # (n, 3) sampled fingertip centres (palm frame)
    volume: float  # convex-hull volume (m^3)


def reach_envelope(f: Finger, samples: int = 20000, seed: int = 0) -> Envelope:
    """The fingertip's workspace: uniform samples of the joint box, and their hull volume."""
    from scipy.spatial import ConvexHull

    rng = np.random.default_rng(seed)
    q = f.q_min + (f.q_max - f.q_min) * rng.uniform(size=(samples, f.dof))
    pts = finger_fk(f, q).tip
    return Envelope(pts, float(ConvexHull(pts).volume))


def save_envelope(env: Envelope, ply: Path, png: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import open3d as o3d

    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(env.points))
    o3d.io.write_point_cloud(str(ply), pc)
    fig = plt.figure(figsize=(9, 4))
    for k, (a, b) in enumerate(((0, 1), (1, 2))):
        ax = fig.add_subplot(1, 2, k + 1)
        ax.scatter(1e3 * env.points[:, a], 1e3 * env.points[:, b], s=0.3, alpha=0.3)
        ax.set_xlabel("xyz"[a] + " (mm)")
        ax.set_ylabel("xyz"[b] + " (mm)")
        ax.set_aspect("equal")
    fig.suptitle(f"{title}: reach envelope, hull volume {env.volume * 1e6:.1f} cm^3")
    fig.tight_layout()
    fig.savefig(png, dpi=90)
    plt.close(fig)
