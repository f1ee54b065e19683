"""A perturbation set: seeded draws of what differs between the nominal model a plan was
made for and the bench it runs on (the ``robustness`` config group).

Each draw scales the object's mass and inertia and the friction coefficient (fingertips and
table alike), moves the object's start pose, changes every fingertip radius and link length
by a manufacturing tolerance, and adds white noise to every drive's torque. The controller
is not told: it keeps the plan's mass, friction and hand. Draws are uniform within the
stated ranges (the start offsets within a ball), the torque noise Gaussian; a set is a pure
function of its seed, so the same seed gives the same set on any machine.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Mapping

import numpy as np

from stages.lib.hands.morphology import Hand

#: the axes a set varies, in the order figures and tables show them
AXES = ("mass", "friction", "position", "rotation_deg", "tip_radius", "link_length",
        "torque_noise")


@dataclass(frozen=True)
class Perturbation:
    mass_scale: float = 1.0
    friction_scale: float = 1.0
    #: the object's start offset (world, m) and rotation (rotation vector, world, rad)
    offset_pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    offset_rot: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: added to every fingertip radius (m)
    tip_radius: float = 0.0
    #: added to each link's length (m), fingers' links in order
    link_length: tuple[float, ...] = ()
    #: standard deviation of the drives' torque noise, as a fraction of each limit
    torque_noise: float = 0.0
    #: seeds the noise's sequence
    noise_seed: int = 0

    def axis_values(self) -> dict[str, float]:
        """One figure per axis of AXES (the size of a vector-valued one)."""
        links = np.asarray(self.link_length, float)
        return {"mass": self.mass_scale, "friction": self.friction_scale,
                "position": float(np.linalg.norm(self.offset_pos)),
                "rotation_deg": float(np.degrees(np.linalg.norm(self.offset_rot))),
                "tip_radius": self.tip_radius,
                "link_length": float(np.abs(links).max(initial=0.0)),
                "torque_noise": self.torque_noise}


def _direction(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Unit vectors (n, 3), uniform on the sphere for u, v uniform in [0, 1]."""
    z = 2.0 * u - 1.0
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    phi = 2.0 * np.pi * v
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def draw(cfg: Mapping[str, Any], n: int, seed: int, n_links: int,
         latin: bool = False) -> list[Perturbation]:
    """``n`` draws from the ranges of a ``robustness`` node, for a hand of ``n_links``
    links. The start offsets are uniform in a ball: a position within ``position`` of the
    nominal one, an orientation within ``rotation_deg`` about an axis uniform on the sphere.
    ``latin``: a Latin hypercube over every quantity, so that a few draws cover each range
    evenly (the refinement's training draws); otherwise independent draws."""
    rng = np.random.default_rng(int(seed))
    d = 9 + n_links
    if latin:
        from scipy.stats import qmc

        U = qmc.LatinHypercube(d, seed=rng).random(n)
    else:
        U = rng.uniform(0.0, 1.0, (n, d))
    lo_m, hi_m = (float(v) for v in cfg["mass"])
    lo_f, hi_f = (float(v) for v in cfg["friction"])
    mass = lo_m + U[:, 0] * (hi_m - lo_m)
    friction = lo_f + U[:, 1] * (hi_f - lo_f)
    # radius^(1/3): uniform in the ball's volume
    dp = _direction(U[:, 2], U[:, 3]) * (float(cfg["position"]) * np.cbrt(U[:, 4]))[:, None]
    rot = np.radians(float(cfg["rotation_deg"]))
    dr = _direction(U[:, 5], U[:, 6]) * (rot * np.cbrt(U[:, 7]))[:, None]
    dtip = (2.0 * U[:, 8] - 1.0) * float(cfg["tip_radius"])
    dlink = (2.0 * U[:, 9:] - 1.0) * float(cfg["link_length"])
    noise_seed = rng.integers(0, 2**31 - 1, n)
    noise = float(cfg["torque_noise"])
    return [Perturbation(float(mass[i]), float(friction[i]), tuple(dp[i].tolist()),
                         tuple(dr[i].tolist()), float(dtip[i]), tuple(dlink[i].tolist()),
                         noise, int(noise_seed[i])) for i in range(n)]


def nominal(n_links: int) -> Perturbation:
    return Perturbation(link_length=(0.0,) * n_links)


def perturbed_hand(hand: Hand, p: Perturbation) -> Hand:
    """The hand as built: its links and fingertips off by the draw's tolerances."""
    if not p.link_length and p.tip_radius == 0.0:
        return hand
    dl = np.asarray(p.link_length, float) if p.link_length else np.zeros(
        sum(f.joints for f in hand.fingers))
    fingers, k = [], 0
    for f in hand.fingers:
        lengths = np.maximum(f.lengths + dl[k:k + f.joints], 0.0)
        k += f.joints
        fingers.append(replace(f, lengths=lengths,
                               tip_radius=max(f.tip_radius + p.tip_radius, 1e-4)))
    return replace(hand, fingers=fingers)


def n_links(hand: Hand) -> int:
    return sum(f.joints for f in hand.fingers)
