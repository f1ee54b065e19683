"""The MuJoCo scene of a task: the hand (stages.lib.hands.export.add_hand: capsule links, sphere
tips, the joints' ranges and couplings) with a torque actuator per coordinate (add_actuators,
as the exported hand.xml has them), the object as a free body with the task's mass, inertia
and shape, the table if the task has one, gravity and friction as the task says; built with
MjSpec.

Contact settings for manipulation (``stage.simulate.scene``): elliptic friction cones (the
planner's cones are exact circles), noslip iterations (MuJoCo's soft contacts otherwise creep
under a steady tangential load), a contact impedance ratio for stiff friction, and the solver
reference (time constant, damping ratio) and impedance stated there. Each hand joint has the
armature and damping stated there too: a drive's reflected rotor inertia and friction, which
also keep the light links of a designed finger stable at the simulation's time step.

The object starts welded where the plan starts it (equality ``hold``); the loop releases it
once the fingers have closed on it.

Contacts the geometry makes at every pose are excluded: a finger's parent and child links
(MuJoCo's own rule), the palm and the links that start on it, and two links of one finger
joined through links shorter than their diameter.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from stages.lib.geometry import so3
from stages.lib.hands.export import add_actuators, add_hand
from stages.lib.hands.morphology import Hand

#: the object's body and geom names, the table's, and the weld that holds the object in place
#: until the grasp has closed
OBJECT, TABLE, HOLD = "object", "table", "hold"
#: tables are this thick (the top at the task's height)
TABLE_THICKNESS = 0.02


@dataclass(frozen=True)
class SceneSettings:
    timestep: float = 1e-3  # s
    impratio: float = 10.0
    noslip_iterations: int = 20
    solref: tuple[float, float] = (0.005, 1.0)  # time constant (s), damping ratio
    solimp: tuple[float, ...] = (0.95, 0.99, 0.001, 0.5, 2.0)
    armature: float = 1e-5  # kg m^2 per joint
    damping: float = 1e-3  # N m s / rad per joint

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any]) -> "SceneSettings":
        return cls(timestep=float(cfg["timestep"]), impratio=float(cfg["impratio"]),
                   noslip_iterations=int(cfg["noslip_iterations"]),
                   solref=tuple(float(v) for v in cfg["solref"]),
                   solimp=tuple(float(v) for v in cfg["solimp"]),
                   armature=float(cfg["armature"]), damping=float(cfg["damping"]))


def _w_first(q: np.ndarray) -> list[float]:
    q = np.asarray(q, dtype=float)
    return [float(q[3]), float(q[0]), float(q[1]), float(q[2])]


def _object_geom(spec: Any, body: Any, shape: Any) -> Any:
    import mujoco

    G = mujoco.mjtGeom
    kind = shape.kind
    if kind == "sphere":
        return body.add_geom(name=OBJECT, type=G.mjGEOM_SPHERE, size=[shape.radius, 0, 0])
    if kind == "box":
        return body.add_geom(name=OBJECT, type=G.mjGEOM_BOX,
                             size=[float(v) for v in shape.half_extents])
    if kind == "cylinder":
        return body.add_geom(name=OBJECT, type=G.mjGEOM_CYLINDER,
                             size=[shape.radius, shape.half_height, 0])
    if kind == "capsule":
        return body.add_geom(name=OBJECT, type=G.mjGEOM_CAPSULE,
                             size=[shape.radius, shape.half_height, 0])
    if kind == "ellipsoid":
        return body.add_geom(name=OBJECT, type=G.mjGEOM_ELLIPSOID,
                             size=[float(v) for v in shape.semi_axes])
    # the egg and user meshes: a convex mesh (MuJoCo collides a mesh by its convex hull)
    from stages.lib.geometry.mesh import surface_mesh

    verts, faces = surface_mesh(shape, 24)
    spec.add_mesh(name=OBJECT, uservert=np.asarray(verts, float).ravel().tolist(),
                  userface=np.asarray(faces, np.int32).ravel().tolist())
    return body.add_geom(name=OBJECT, type=G.mjGEOM_MESH, meshname=OBJECT)


def _excluded_pairs(hand: Hand) -> list[tuple[str, str]]:
    from stages.lib.hands.collision import starts_on_palm

    pairs = []
    for f in hand.fingers:
        for a in range(f.joints):
            if starts_on_palm(f, a):  # the palm is welded to the world: MuJoCo keeps those
                pairs.append(("palm", f"{f.name}_link{a}"))
            for b in range(a + 2, f.joints):
                if float(np.sum(f.lengths[a + 1:b])) < 2.0 * f.link_radius:
                    pairs.append((f"{f.name}_link{a}", f"{f.name}_link{b}"))
    return pairs


def build_scene(hand: Hand, base_p: np.ndarray, base_q: np.ndarray, shape: Any, mass: float,
                inertia: np.ndarray, mu: float, gravity: np.ndarray,
                table: Mapping[str, Any] | None, object_pos: np.ndarray,
                object_quat: np.ndarray, settings: SceneSettings, name: str = "scene") -> Any:
    """The scene as an MjSpec (uncompiled), the object at (object_pos, object_quat)."""
    import mujoco

    spec = mujoco.MjSpec()
    spec.modelname = name
    spec.compiler.degree = False  # joint ranges in radians
    opt = spec.option
    opt.timestep = settings.timestep
    opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    opt.impratio = settings.impratio
    opt.noslip_iterations = settings.noslip_iterations
    opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    opt.gravity = [float(v) for v in gravity]
    # the fingertips and the object: point contacts with Coulomb friction, as planned
    spec.default.geom.condim = 3
    spec.default.geom.friction = [float(mu), 0.0, 0.0]
    spec.default.geom.solref = list(settings.solref)
    spec.default.geom.solimp = list(settings.solimp)
    spec.default.joint.armature = settings.armature
    spec.default.joint.damping = [settings.damping, 0.0, 0.0]  # linear viscous only
    spec.worldbody.add_light(pos=[0, 0, 1.0], dir=[0, 0, -1.0])
    add_hand(spec, spec.worldbody, hand, base_p, base_q)
    for a, b in _excluded_pairs(hand):
        spec.add_exclude(bodyname1=a, bodyname2=b)
    add_actuators(spec, hand)
    body = spec.worldbody.add_body(name=OBJECT, pos=[float(v) for v in object_pos],
                                   quat=_w_first(object_quat))
    body.add_freejoint(name=OBJECT)
    geom = _object_geom(spec, body, shape)
    geom.rgba = [0.8, 0.6, 0.3, 1.0]
    geom.density = 0.0  # the body's inertial is the task's, not the geometry's
    I = np.asarray(inertia, dtype=float)
    body.explicitinertial = True
    body.mass = float(mass)
    body.ipos = [0.0, 0.0, 0.0]
    body.fullinertia = [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]
    # the object held where it starts while the fingers close on it (released by the loop)
    # (anchor at the object's origin; a zero relative pose means "as placed"; torque scale 1)
    spec.add_equality(name=HOLD, type=mujoco.mjtEq.mjEQ_WELD, name1=OBJECT,
                      objtype=mujoco.mjtObj.mjOBJ_BODY, data=[0.0] * 10 + [1.0, 0.0],
                      solref=list(settings.solref))
    if table is not None:
        h = float(table["height"])
        # MuJoCo gives a contact the larger friction of its two geoms unless one has the
        # higher priority: the table's, so that its contacts slide with the table's mu, as the
        # floating and whole-hand plans assume, not with the object's
        spec.worldbody.add_geom(name=TABLE, type=mujoco.mjtGeom.mjGEOM_BOX,
                                size=[0.5, 0.5, TABLE_THICKNESS / 2],
                                pos=[0.0, 0.0, h - TABLE_THICKNESS / 2],
                                friction=[float(table["mu"]), 0.0, 0.0], priority=1,
                                rgba=[0.6, 0.6, 0.6, 1.0])
    return spec


@dataclass
class Scene:
    """A compiled scene and where its parts are: per hand coordinate its joints' qpos and qvel
    addresses and ratios, the actuators, the object's qpos/qvel addresses and body, the geoms
    of each finger."""

    model: Any
    data: Any
    hand: Hand
    joint_qpos: list[np.ndarray]  # per coordinate: qpos addresses of its joints
    joint_dof: list[np.ndarray]  # per coordinate: dof addresses of its joints
    joint_ratio: list[np.ndarray]
    actuators: np.ndarray  # (nq,) actuator id per coordinate
    object_body: int
    object_qpos: int
    object_dof: int
    finger_geoms: list[np.ndarray]  # per finger
    object_geom: int
    table_geom: int | None
    tip_sites: np.ndarray  # (n_fingers,) site id of each fingertip centre
    coupling: np.ndarray  # (nv, nq): joint rates per coordinate rate

    def __post_init__(self) -> None:
        # the finger of each geom, -1 for geoms of no finger
        self.geom_finger = np.full(self.model.ngeom, -1)
        for i, g in enumerate(self.finger_geoms):
            self.geom_finger[g] = i
        # each coordinate read at its first joint, in one gather per step (the loop's hot path)
        self._first_qpos = np.array([a[0] for a in self.joint_qpos], dtype=np.int64)
        self._first_dof = np.array([a[0] for a in self.joint_dof], dtype=np.int64)
        self._first_ratio = np.array([r[0] for r in self.joint_ratio], dtype=float)
        # (nq, nv) rows of the coupling with their joints' dofs: the bias per coordinate
        self._bias_dofs = np.flatnonzero(self.coupling.any(axis=1))
        self._bias_map = np.ascontiguousarray(self.coupling[self._bias_dofs].T)
        # the hand's geoms (every finger's and the palm's), as a mask over geom ids
        self._hand_geom = self.geom_finger >= 0
        self._hand_geom[self.model.geom("palm").id] = True

    @classmethod
    def compile(cls, spec: Any, hand: Hand) -> "Scene":
        import mujoco

        model = spec.compile()
        data = mujoco.MjData(model)
        qpos, dofs, ratios, acts = [], [], [], []
        finger_geoms = []
        for f in hand.fingers:
            for d in range(f.dof):
                js = np.flatnonzero(f.source == d)
                ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{f.name}_j{i}")
                       for i in js]
                qpos.append(np.array([model.jnt_qposadr[i] for i in ids]))
                dofs.append(np.array([model.jnt_dofadr[i] for i in ids]))
                ratios.append(np.asarray(f.ratio[js], dtype=float))
                acts.append(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR,
                                              f"{f.name}_q{d}"))
            bodies = {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{f.name}_link{i}")
                      for i in range(f.joints)}
            finger_geoms.append(np.flatnonzero(np.isin(model.geom_bodyid, list(bodies))))
        ob = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, OBJECT)
        oj = model.body_jntadr[ob]
        table = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, TABLE)
        sites = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"{f.name}_tip")
                          for f in hand.fingers])
        C = np.zeros((model.nv, len(dofs)))
        for k, (a, r) in enumerate(zip(dofs, ratios)):
            C[a, k] = r
        data.eq_active[model.equality(HOLD).id] = 0  # free unless a loop holds it
        return cls(model, data, hand, qpos, dofs, ratios, np.asarray(acts), ob,
                   int(model.jnt_qposadr[oj]), int(model.jnt_dofadr[oj]), finger_geoms,
                   mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, OBJECT),
                   table if table >= 0 else None, sites, C)

    def hold_object(self, on: bool) -> None:
        """Weld the object where it started (on) or let it move (off)."""
        self.data.eq_active[self.model.equality(HOLD).id] = int(on)

    def set_hand(self, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        """Joint positions (and speeds) from the hand's coordinates (nq,)."""
        for k, (adr, r) in enumerate(zip(self.joint_qpos, self.joint_ratio)):
            self.data.qpos[adr] = r * q[k]
        if qd is not None:
            for k, (adr, r) in enumerate(zip(self.joint_dof, self.joint_ratio)):
                self.data.qvel[adr] = r * qd[k]

    def hand_q(self) -> tuple[np.ndarray, np.ndarray]:
        """The hand's coordinates and their rates, read at each coordinate's first joint."""
        return (self.data.qpos[self._first_qpos] / self._first_ratio,
                self.data.qvel[self._first_dof] / self._first_ratio)

    def hand_bias(self) -> np.ndarray:
        """Gravity and velocity-dependent forces on each coordinate (nq,): what a
        compensating drive adds (the joints' generalised forces through the coupling)."""
        return self._bias_map @ self.data.qfrc_bias[self._bias_dofs]

    def coordinate_inertia(self, q: np.ndarray) -> np.ndarray:
        """Each coordinate's diagonal of the joint-space mass matrix at q (nq,), through its
        coupling (armature included); the object and the rest of the state untouched."""
        import mujoco

        keep = self.data.qpos.copy()
        self.set_hand(q)
        mujoco.mj_forward(self.model, self.data)
        M = self.mass_matrix()
        self.data.qpos[:] = keep
        mujoco.mj_forward(self.model, self.data)
        return np.diag(M).copy()

    def mass_matrix(self) -> np.ndarray:
        """The hand's mass matrix in its coordinates (nq, nq), C^T M C, at the current state
        (as MuJoCo last computed it)."""
        import mujoco

        M = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, self.data, M)
        return self.coupling.T @ M @ self.coupling

    def tips(self) -> tuple[np.ndarray, np.ndarray]:
        """The fingertip centres (n_fingers, 3) and their Jacobians with respect to the hand's
        coordinates (n_fingers, 3, nq), at the current state."""
        import mujoco

        x = self.data.site_xpos[self.tip_sites].copy()
        J = np.zeros((len(self.tip_sites), 3, self.model.nv))
        for i, s in enumerate(self.tip_sites):
            mujoco.mj_jacSite(self.model, self.data, J[i], None, int(s))
        return x, J @ self.coupling

    def tip_positions(self, q: np.ndarray) -> np.ndarray:
        """The fingertip centres (K, n_fingers, 3) at hand coordinates q (K, nq), by MuJoCo's
        forward kinematics; the scene's state is left as it was."""
        import mujoco

        keep = self.data.qpos.copy()
        out = np.empty((len(q), len(self.tip_sites), 3))
        for k, qk in enumerate(np.asarray(q, float)):
            self.set_hand(qk)
            mujoco.mj_kinematics(self.model, self.data)
            out[k] = self.data.site_xpos[self.tip_sites]
        self.data.qpos[:] = keep
        mujoco.mj_forward(self.model, self.data)
        return out

    def tip_jacobians(self, q: np.ndarray, points: np.ndarray, fingers: np.ndarray
                      ) -> np.ndarray:
        """Jacobians (N, 3, nq) with respect to the hand's coordinates of world points (N, 3)
        fixed to the distal bodies of ``fingers`` (N,), at coordinates q (nq,); the scene's
        state is left as it was."""
        import mujoco

        keep = self.data.qpos.copy()
        self.set_hand(q)
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)
        J = np.zeros((len(points), 3, self.model.nv))
        for k, (p, f) in enumerate(zip(np.asarray(points, float), fingers)):
            body = int(self.model.site_bodyid[self.tip_sites[int(f)]])
            mujoco.mj_jac(self.model, self.data, J[k], None, p, body)
        self.data.qpos[:] = keep
        mujoco.mj_forward(self.model, self.data)
        return J @ self.coupling

    def set_object(self, pos: np.ndarray, quat: np.ndarray) -> None:
        a = self.object_qpos
        self.data.qpos[a:a + 3] = pos
        self.data.qpos[a + 3:a + 7] = _w_first(quat)

    def object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        a = self.object_qpos
        w = self.data.qpos[a + 3:a + 7]
        return self.data.qpos[a:a + 3].copy(), so3.normalize(np.array([w[1], w[2], w[3], w[0]]))

    def object_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """The object's linear and angular velocity, both in the world (MuJoCo's free joint
        gives the angular one in the body's frame)."""
        a = self.object_dof
        _, quat = self.object_pose()
        return (self.data.qvel[a:a + 3].copy(),
                so3.to_matrix(quat) @ self.data.qvel[a + 3:a + 6])

    def hand_contacts(self) -> list[tuple[int, int, float]]:
        """MuJoCo contacts between two hand geoms: (geom 1, geom 2, penetration m)."""
        n = self.data.ncon
        geom = self.data.contact.geom[:n]
        both = self._hand_geom[geom].all(axis=1) if n else np.zeros(0, bool)
        dist = self.data.contact.dist[:n]
        return [(int(geom[k, 0]), int(geom[k, 1]), float(-dist[k]))
                for k in np.flatnonzero(both)]

    def hand_penetration(self) -> float:
        """The deepest penetration between two hand geoms (m; 0 without such contact)."""
        n = self.data.ncon
        if n == 0:
            return 0.0
        both = self._hand_geom[self.data.contact.geom[:n]].all(axis=1)
        return float(max(-self.data.contact.dist[:n][both].min(initial=np.inf), 0.0)
                     if both.any() else 0.0)

    def finger_forces(self) -> np.ndarray:
        """(n_fingers, 3) world force each finger applies on the object, summed over its
        contacts."""
        return self.finger_contacts()[0]

    def finger_contacts(self) -> tuple[np.ndarray, np.ndarray]:
        """Each finger's force on the object (n_fingers, 3, world, summed over its contacts)
        and the mean contact normal into the object (n_fingers, 3; zero without contact).

        The contact-frame force of a contact is its rows of the constraint force (what
        mj_contactForce returns for elliptic cones, the scene's), read for all contacts at
        once."""
        nf = len(self.finger_geoms)
        out = np.zeros((nf, 3))
        normal = np.zeros((nf, 3))
        n = self.data.ncon
        if n == 0:
            return out, normal
        con = self.data.contact
        geom = con.geom[:n]
        on_object = geom == self.object_geom
        other = np.where(on_object[:, 0], geom[:, 1], geom[:, 0])
        owner = self.geom_finger[other]
        adr = con.efc_address[:n]
        k = np.flatnonzero(on_object.any(axis=1) & (owner >= 0) & (adr >= 0))
        if len(k) == 0:
            return out, normal
        dim = con.dim[:n][k]
        f3 = np.zeros((len(k), 3))  # normal, tangents
        efc = self.data.efc_force
        for i in range(3):
            has = dim > i
            f3[has, i] = efc[adr[k][has] + i]
        frames = con.frame[:n][k].reshape(-1, 3, 3)  # rows: normal, tangents (world)
        # on geom2 from geom1 (MuJoCo's normal points geom1 to geom2): signed to the object
        sign = np.where(on_object[k, 1], 1.0, -1.0)[:, None]
        # summed per finger: a (fingers, contacts) incidence matrix, one product each
        onehot = (owner[k][None] == np.arange(nf)[:, None]).astype(float)
        out = onehot @ (sign * np.einsum("kji,kj->ki", frames, f3))
        normal = onehot @ (sign * frames[:, 0])
        norm = np.linalg.norm(normal, axis=1, keepdims=True)
        return out, np.divide(normal, norm, out=np.zeros_like(normal), where=norm > 0)
