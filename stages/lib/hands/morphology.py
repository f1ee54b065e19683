"""A hand's morphology: fingers as serial chains of revolute joints.

Convention (that of 002's Karlsruhe finger, eq. 5.3): the base frame of a finger sits on the
palm at ``base_pos``/``base_quat`` (palm frame). Joint i turns about ``axes[i]``, a unit
vector in the frame of link i-1 (the finger's base frame for the first joint), at the end of
link i-1; link i then extends ``lengths[i]`` along its own x axis. The fingertip is a
hemisphere of ``tip_radius`` centred at the end of the last link, usable on its front (the
half about the last link's +x axis); a finger may instead have a full sphere as its tip
(``tip_surface: sphere``), usable all round. Links are capsules of ``link_radius``. Angles in
rad, lengths in m, torques in N m.

Joints may be coupled (the DLR Hand II's medial and distal joints turn 1:1): joint i's angle
is ``ratio[i] * q[source[i]]``; the finger's degrees of freedom are its independent
coordinates q, to which limits and torque limits refer.

Every coordinate also has a speed limit ``v_max`` (rad/s) and an acceleration limit ``a_max``
(rad/s^2): what the finger's drive can do. Without them a finger gets ``V_MAX`` and ``A_MAX``,
what a small servo-driven finger joint does (a hobby or Dynamixel-class servo turns at 5-7
rad/s under load).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from stages.lib.geometry import so3

#: a joint's speed and acceleration limits when its hand names none
V_MAX = 6.0  # rad/s
A_MAX = 200.0  # rad/s^2
#: a fingertip's usable surface: its front hemisphere, or all of its sphere
TIP_SURFACES = ("hemisphere", "sphere")


@dataclass
class Finger:
    name: str
    base_pos: np.ndarray
    base_quat: np.ndarray
    axes: np.ndarray  # (k, 3)
    lengths: np.ndarray  # (k,)
    q_min: np.ndarray  # (k,)
    q_max: np.ndarray  # (k,)
    tau_max: np.ndarray  # (k,)
    link_radius: float = 0.008
    tip_radius: float = 0.01
    source: np.ndarray | None = None  # (k,) dof index driving each joint
    ratio: np.ndarray | None = None  # (k,) joint angle per unit of its dof
    v_max: np.ndarray | float = V_MAX  # (dof,) speed limits
    a_max: np.ndarray | float = A_MAX  # (dof,) acceleration limits
    tip_surface: str = "hemisphere"  # or "sphere"

    def __post_init__(self) -> None:
        self.base_pos = np.asarray(self.base_pos, dtype=float).reshape(3)
        self.base_quat = so3.normalize(np.asarray(self.base_quat, dtype=float).reshape(4))
        axes = np.asarray(self.axes, dtype=float).reshape(-1, 3)
        norms = np.linalg.norm(axes, axis=1)
        if np.any(norms < 1e-12):
            raise ValueError(f"finger {self.name}: a joint axis is zero")
        self.axes = axes / norms[:, None]
        k = len(self.axes)
        self.lengths = np.asarray(self.lengths, dtype=float).reshape(k)
        self.source = (np.arange(k) if self.source is None
                       else np.asarray(self.source, dtype=np.int64).reshape(k))
        self.ratio = (np.ones(k) if self.ratio is None
                      else np.asarray(self.ratio, dtype=float).reshape(k))
        n = int(self.source.max()) + 1
        if sorted(set(self.source.tolist())) != list(range(n)):
            raise ValueError(f"finger {self.name}: joint sources must cover 0..{n - 1}")
        self.q_min = np.broadcast_to(np.asarray(self.q_min, dtype=float), (n,)).copy()
        self.q_max = np.broadcast_to(np.asarray(self.q_max, dtype=float), (n,)).copy()
        self.tau_max = np.broadcast_to(np.asarray(self.tau_max, dtype=float), (n,)).copy()
        self.v_max = np.broadcast_to(np.asarray(self.v_max, dtype=float), (n,)).copy()
        self.a_max = np.broadcast_to(np.asarray(self.a_max, dtype=float), (n,)).copy()
        if self.tip_surface not in TIP_SURFACES:
            raise ValueError(f"finger {self.name}: tip_surface must be one of "
                             f"{', '.join(TIP_SURFACES)}")
        if np.any(self.v_max <= 0) or np.any(self.a_max <= 0):
            raise ValueError(f"finger {self.name}: speed and acceleration limits must be > 0")
        if np.any(self.lengths < 0):
            raise ValueError(f"finger {self.name}: negative link length")
        if np.any(self.q_min > self.q_max):
            raise ValueError(f"finger {self.name}: joint limits with q_min > q_max")

    @property
    def tip_angle_max_deg(self) -> float:
        """How far from the last link's axis a contact on the tip may lie."""
        # the hemisphere's surface ends 90 degrees from its axis, at its equator
        return 90.0 if self.tip_surface == "hemisphere" else 180.0

    @property
    def dof(self) -> int:
        """Independent joint coordinates."""
        return int(self.source.max()) + 1

    @property
    def joints(self) -> int:
        return len(self.axes)

    def joint_angles(self, q: np.ndarray) -> np.ndarray:
        """Angles of every joint (..., k) from the coordinates q (..., dof)."""
        return np.asarray(q, dtype=float)[..., self.source] * self.ratio


@dataclass
class Hand:
    name: str
    fingers: list[Finger]
    #: density of the capsule links (kg/m^3), for the inertias of the pinocchio model
    density: float = 1200.0
    #: the palm as a disc of this radius in the palm frame's xy plane (finger bases lie on it)
    palm_radius: float = 0.05
    notes: str = ""

    @property
    def nq(self) -> int:
        return sum(f.dof for f in self.fingers)

    def q_slices(self) -> list[slice]:
        out, o = [], 0
        for f in self.fingers:
            out.append(slice(o, o + f.dof))
            o += f.dof
        return out

    @property
    def q_min(self) -> np.ndarray:
        return np.concatenate([f.q_min for f in self.fingers])

    @property
    def q_max(self) -> np.ndarray:
        return np.concatenate([f.q_max for f in self.fingers])

    @property
    def tau_max(self) -> np.ndarray:
        return np.concatenate([f.tau_max for f in self.fingers])

    @property
    def v_max(self) -> np.ndarray:
        return np.concatenate([f.v_max for f in self.fingers])

    @property
    def a_max(self) -> np.ndarray:
        return np.concatenate([f.a_max for f in self.fingers])

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "density": self.density, "palm_radius": self.palm_radius,
                "notes": self.notes,
                "fingers": [{"name": f.name, "base_pos": f.base_pos.tolist(),
                             "base_quat": f.base_quat.tolist(), "axes": f.axes.tolist(),
                             "lengths": f.lengths.tolist(), "q_min": f.q_min.tolist(),
                             "q_max": f.q_max.tolist(), "tau_max": f.tau_max.tolist(),
                             "v_max": f.v_max.tolist(), "a_max": f.a_max.tolist(),
                             "tip_surface": f.tip_surface,
                             "link_radius": f.link_radius, "tip_radius": f.tip_radius,
                             "source": f.source.tolist(), "ratio": f.ratio.tolist()}
                            for f in self.fingers]}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Hand":
        fingers = []
        for i, f in enumerate(d["fingers"]):
            quat = f.get("base_quat")
            if quat is None and f.get("base_x") is not None:
                # the finger's x axis (where it points at zero angles) and z axis (its first
                # joint's axis, usually) in palm coordinates
                x = np.asarray(f["base_x"], dtype=float)
                z = np.asarray(f["base_z"], dtype=float)
                x, z = x / np.linalg.norm(x), z / np.linalg.norm(z)
                if abs(float(x @ z)) > 1e-9:
                    raise ValueError(f"finger {i}: base_x and base_z must be orthogonal")
                quat = so3.from_matrix(np.stack([x, np.cross(z, x), z], axis=1))
            if quat is None:
                quat = so3.from_rpy(np.radians(np.asarray(f.get("base_rpy_deg", [0, 0, 0]),
                                                          dtype=float)))
            deg = bool(f.get("limits_deg", False))

            def limit(name: str, default: float) -> np.ndarray:
                # limits_deg converts the given limits; the default is one in radians
                v = f.get(name)
                if v is None:
                    return np.asarray(default)
                return np.radians(np.asarray(v, dtype=float)) if deg else np.asarray(v, float)

            def value(name: str, default: Any) -> Any:
                # a finger's own, else the hand-wide one, else the default
                v = f.get(name)
                return v if v is not None else (d.get(name) if d.get(name) is not None
                                                else default)

            fingers.append(Finger(
                name=str(f.get("name", f"finger{i}")), base_pos=f["base_pos"], base_quat=quat,
                axes=f["axes"], lengths=f["lengths"],
                q_min=limit("q_min", -np.pi), q_max=limit("q_max", np.pi),
                tau_max=value("tau_max", 1.0), v_max=value("v_max", V_MAX),
                a_max=value("a_max", A_MAX),
                tip_surface=str(value("tip_surface", "hemisphere")),
                link_radius=float(value("link_radius", 0.008)),
                tip_radius=float(value("tip_radius", 0.01)), source=f.get("source"),
                ratio=f.get("ratio")))
        return cls(name=str(d.get("name", "hand")), fingers=fingers,
                   density=float(d.get("density", 1200.0)),
                   palm_radius=float(d.get("palm_radius", 0.05)), notes=str(d.get("notes", "")))


def random_hand(rng: np.random.Generator, n_fingers: int = 3,
                dofs: Sequence[int] | None = None) -> Hand:
    """A random but well-formed morphology (tests, synthesis starts)."""
    fingers = []
    for j in range(n_fingers):
        k = int(dofs[j]) if dofs is not None else int(rng.integers(2, 5))
        ang = 2 * np.pi * j / n_fingers
        fingers.append(Finger(
            name=f"finger{j}", base_pos=[0.04 * np.cos(ang), 0.04 * np.sin(ang), 0.0],
            base_quat=so3.normalize(rng.normal(size=4)), axes=rng.normal(size=(k, 3)),
            lengths=rng.uniform(0.02, 0.06, size=k), q_min=-2.0, q_max=2.0, tau_max=0.5,
            link_radius=0.006, tip_radius=0.008))
    return Hand("random", fingers)
