"""The MuJoCo scene and the closed loop (stages.lib.physics): a held object does not creep, every
catalogue task's scene compiles with its object, table and gravity, hands are collision-free
at rest, actuators and joint ranges are the hand's, and the track controller follows a
plan."""
from __future__ import annotations

import numpy as np
import pytest
from omegaconf import OmegaConf

from stages.lib.geometry import so3
from stages.lib.geometry.shapes import Sphere
from stages.lib.hands.analysis import ik_batch, joint_torques
from stages.lib.hands.kinematics import finger_fk
from stages.lib.hands.morphology import Finger, Hand
from stages.lib.physics.controllers import Plan, Track
from stages.lib.physics.loop import outcome, simulate
from stages.lib.physics.scene import Scene, SceneSettings, build_scene

mujoco = pytest.importorskip("mujoco")

RADIUS, CENTRE, MASS = 0.03, np.array([0.0, 0.0, 0.10]), 0.1
SETTINGS = SceneSettings(armature=2e-3)


def three_finger_hand() -> Hand:
    """Three planar fingers on a circle of the palm, 120 degrees apart, pointing up."""
    fingers = []
    for i in range(3):
        a = 2 * np.pi * i / 3
        radial = np.array([np.cos(a), np.sin(a), 0.0])
        x = np.array([0.0, 0.0, 1.0])
        z = radial
        R = np.stack([x, np.cross(z, x), z], axis=1)
        fingers.append(Finger(f"f{i}", base_pos=0.045 * radial, base_quat=so3.from_matrix(R),
                              axes=[[0.0, 1.0, 0.0]] * 3, lengths=[0.05, 0.04, 0.03],
                              q_min=-2.5, q_max=2.5, tau_max=1.0, link_radius=0.006,
                              tip_radius=0.01))
    return Hand("three", fingers)


def grasp(hand: Hand, squeeze: float = 1.5) -> tuple[np.ndarray, np.ndarray]:
    """Joint coordinates touching the sphere at its equator, and the joint torques of
    inward forces ``squeeze`` (N) each plus a third of the weight upwards."""
    qs, forces = [], []
    for f in hand.fingers:
        radial = f.base_pos / np.linalg.norm(f.base_pos)
        centre = CENTRE + (RADIUS + f.tip_radius) * radial
        q, err = ik_batch(f, centre, np.array([[0.3, 0.3, 0.3], [-0.3, -0.3, -0.3]]))
        k = int(np.argmin(err))
        assert err[k] < 1e-6
        qs.append(q[k])
        forces.append(-squeeze * radial + np.array([0.0, 0.0, MASS * 9.81 / 3]))
    q = np.concatenate(qs)
    return q, joint_torques(hand, q[None], np.array(forces)[None])[0]


def held_scene(noslip: int = SETTINGS.noslip_iterations) -> tuple[Scene, np.ndarray, np.ndarray]:
    hand = three_finger_hand()
    q, tau = grasp(hand)
    s = SceneSettings(armature=SETTINGS.armature, noslip_iterations=noslip)
    spec = build_scene(hand, np.zeros(3), so3.identity(), Sphere(RADIUS), MASS,
                       0.4 * MASS * RADIUS**2 * np.eye(3), 0.8, np.array([0, 0, -9.81]),
                       None, CENTRE, so3.identity(), s)
    scene = Scene.compile(spec, hand)
    scene.set_hand(q)
    mujoco.mj_forward(scene.model, scene.data)
    return scene, q, tau


def hold(scene: Scene, q: np.ndarray, tau: np.ndarray, seconds: float,
         feedback=None) -> dict:
    t = np.array([0.0, seconds])
    ctl = Track(Plan(t, np.stack([q, q])), Plan(t, np.stack([tau, tau])),
                kp=scene.hand.tau_max / 2.0, kd=np.full(len(q), 0.05),
                inertia=scene.coordinate_inertia(q), feedback=feedback)
    return simulate(scene, ctl, seconds, record_every=10)


def test_an_object_held_by_three_fingers_under_gravity_creeps_less_than_a_millimetre():
    scene, q, tau = held_scene()
    sim = hold(scene, q, tau, 2.2)
    p = sim["object_pos"]
    settled = int(np.searchsorted(sim["t"], 0.2))
    creep = np.linalg.norm(p[-1] - p[settled])
    assert creep < 1e-3, creep
    assert np.linalg.norm(p - CENTRE, axis=1).max() < 2e-3  # held where it was put
    # every finger presses: about the squeeze inwards, the weight shared upwards
    f = sim["finger_force"][-1]
    assert np.all(np.linalg.norm(f, axis=1) > 1.0)
    assert abs(f[:, 2].sum() - MASS * 9.81) < 0.05 * MASS * 9.81


def test_the_held_object_drops_without_the_squeeze():
    scene, q, _ = held_scene()
    sim = hold(scene, q, np.zeros_like(q), 0.5)
    # it falls through the fingers, and the fall stops the run
    assert str(sim["stop_reason"]).startswith("falling")
    assert CENTRE[2] - sim["object_pos"][-1, 2] > 0.01


def test_scene_carries_the_hands_actuators_ranges_and_the_objects_inertia():
    scene, q, _ = held_scene()
    m = scene.model
    hand = scene.hand
    assert m.nu == hand.nq
    assert np.allclose(m.actuator_ctrlrange[scene.actuators], np.c_[-hand.tau_max, hand.tau_max])
    lo = np.concatenate([f.q_min for f in hand.fingers])
    hi = np.concatenate([f.q_max for f in hand.fingers])
    j = np.concatenate(scene.joint_qpos)
    assert np.allclose(m.jnt_range[[m.jnt_qposadr.tolist().index(a) for a in j]], np.c_[lo, hi])
    b = scene.object_body
    assert m.body_mass[b] == pytest.approx(MASS)
    assert np.allclose(m.body_inertia[b], 0.4 * MASS * RADIUS**2)
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC and m.opt.noslip_iterations > 0
    # joint coordinates and speeds read back as set
    scene.set_hand(q, 0.1 * np.ones_like(q))
    q2, qd2 = scene.hand_q()
    assert np.allclose(q2, q) and np.allclose(qd2, 0.1)


def test_coupled_joints_read_and_drive_as_one_coordinate():
    from stages.lib.hands.reference import load

    from pipeline.app import compose_config

    cfg = compose_config(["hand=dlr2"])
    hand = load(OmegaConf.to_container(cfg.hand, resolve=True))
    spec = build_scene(hand, np.zeros(3), so3.identity(), Sphere(0.05), 0.1,
                       1e-4 * np.eye(3), 0.8, np.zeros(3), None, np.array([0, 0, 0.5]),
                       so3.identity(), SETTINGS)
    scene = Scene.compile(spec, hand)
    q = 0.5 * (hand.q_min + hand.q_max)
    scene.set_hand(q)
    mujoco.mj_forward(scene.model, scene.data)
    assert np.allclose(scene.hand_q()[0], q)
    # a coupled coordinate's follower sits where the coupling says
    f = hand.fingers[0]
    js = np.flatnonzero(f.source == 2)
    assert len(js) == 2
    assert np.allclose(scene.data.qpos[scene.joint_qpos[2]], f.ratio[js] * q[2])


@pytest.mark.parametrize("hand_name", ["dlr2", "human", "karlsruhe"])
def test_reference_hands_are_collision_free_at_rest(hand_name):
    from stages.lib.hands.reference import load

    from pipeline.app import compose_config

    cfg = compose_config([f"hand={hand_name}"])
    hand = load(OmegaConf.to_container(cfg.hand, resolve=True))
    spec = build_scene(hand, np.zeros(3), so3.identity(), Sphere(0.02), 0.1,
                       1e-5 * np.eye(3), 0.8, np.zeros(3), None, np.array([0, 0, 1.0]),
                       so3.identity(), SETTINGS)
    scene = Scene.compile(spec, hand)
    scene.set_hand(np.clip(np.zeros(hand.nq), hand.q_min, hand.q_max))
    mujoco.mj_forward(scene.model, scene.data)
    assert scene.hand_contacts() == []


def test_every_catalogue_scene_compiles_with_its_object_table_and_gravity():
    from pipeline.app import compose_config
    from pipeline.regress import catalogue
    from stages.lib.tasks.model import ObjectModel, gravity_vector, start_quat

    hand = three_finger_hand()
    for task in catalogue():
        cfg = compose_config([f"task={task}"])
        t = OmegaConf.to_container(cfg.task, resolve=True)
        obj = ObjectModel.from_config(OmegaConf.to_container(cfg.object, resolve=True))
        spec = build_scene(hand, np.zeros(3), so3.identity(), obj.shape, obj.mass,
                           obj.inertia, float(t["mu"]), gravity_vector(t), t.get("table"),
                           np.asarray(t["start"]["pos"], float), start_quat(t["start"]),
                           SETTINGS, name=task)
        scene = Scene.compile(spec, hand)
        m = scene.model
        assert m.body_mass[scene.object_body] == pytest.approx(obj.mass), task
        assert np.allclose(np.sort(m.body_inertia[scene.object_body]),
                           np.sort(np.linalg.eigvalsh(obj.inertia)), rtol=1e-6), task
        assert np.allclose(m.opt.gravity, gravity_vector(t)), task
        assert (scene.table_geom is not None) == (t.get("table") is not None), task
        assert scene.object_pose()[0] == pytest.approx(np.asarray(t["start"]["pos"])), task
        # the written scene loads on its own
        assert mujoco.MjModel.from_xml_string(spec.to_xml()).nu == hand.nq, task


@pytest.mark.parametrize("table_mu,object_mu", [(0.3, 1.0), (0.6, 0.4)])
def test_a_table_contact_slides_with_the_tables_friction(table_mu, object_mu):
    """Floating and whole-hand plans put the table's mu on its contacts; so does the scene,
    whichever of the two geoms has the larger friction: a box pushed sideways on the table
    slides with kinetic friction table_mu * weight, opposing the slide."""
    from stages.lib.geometry.shapes import Box

    hand = three_finger_hand()
    half, mass = np.array([0.03, 0.03, 0.005]), 0.2  # a flat box: it hardly pitches
    table = {"height": 0.0, "mu": table_mu}
    spec = build_scene(hand, np.array([0.0, 0.0, -0.5]), so3.identity(), Box(half), mass,
                       mass / 3 * np.diag(half @ half - half**2), object_mu,
                       np.array([0.0, 0.0, -9.81]), table, np.array([0.0, 0.0, half[2]]),
                       so3.identity(), SETTINGS)
    scene = Scene.compile(spec, hand)
    m, d = scene.model, scene.data
    m.eq_active0[:] = 0
    d.eq_active[:] = 0  # the object free on the table, the hand far below it
    mujoco.mj_forward(m, d)
    for _ in range(500):  # settle
        mujoco.mj_step(m, d)
    dof = scene.object_dof
    d.qvel[dof] = 0.5  # slide along +x
    friction, speeds = [], []
    for _ in range(100):
        mujoco.mj_step(m, d)
        f = np.zeros(3)
        for i in range(d.ncon):
            c = d.contact[i]
            if {c.geom1, c.geom2} == {scene.object_geom, scene.table_geom}:
                assert c.friction[0] == pytest.approx(table_mu)
                w = np.zeros(6)
                mujoco.mj_contactForce(m, d, i, w)
                frame = c.frame.reshape(3, 3)  # rows: normal, then the two tangents
                sign = 1.0 if c.geom2 == scene.object_geom else -1.0
                f += sign * frame.T @ w[:3]  # the force on the object, world axes
        friction.append(f)
        speeds.append(d.qvel[dof])
    friction, speeds = np.array(friction), np.array(speeds)
    sliding = np.flatnonzero(speeds > 0.05)
    assert len(sliding) >= 10
    # impulses over the slide (single steps of a box's four corner contacts chatter, and
    # it rocks on them a little): its friction is on the cone's edge, opposing the slide
    fx, fz = friction[sliding, 0].sum(), friction[sliding, 2].sum()
    assert fz > 0
    assert -fx / fz == pytest.approx(table_mu, rel=0.02)


def test_outcome_judges_a_run_against_the_plan():
    t = np.linspace(0.0, 1.0, 11)
    p = np.c_[0.01 * t, np.zeros((11, 2))]
    quat = so3.exp(np.c_[np.zeros((11, 2)), 0.5 * t])
    ts = np.linspace(0.0, 1.0, 101)
    sim = {"t": ts, "object_pos": np.c_[0.01 * ts, np.zeros((101, 2))],
           "object_quat": so3.exp(np.c_[np.zeros((101, 2)), 0.5 * ts]),
           "finger_force": np.ones((101, 2, 3)), "tau": np.zeros((101, 3)),
           "hand_penetration": np.zeros(101)}
    ok = outcome(sim, t, p, quat, np.ones(3))
    assert ok["success"] and ok["position_error_max"] < 1e-12
    off = dict(sim, object_pos=sim["object_pos"] + [0.0, 0.0, -0.006])
    res = outcome(off, t, p, quat, np.ones(3))
    assert not res["success"] and res["position_error_final"] == pytest.approx(0.006)
    assert res["cause"].startswith("slip")
    lost = dict(sim, finger_force=np.where(ts[:, None, None] > 0.5, 0.0, 1.0)
                * np.ones((101, 2, 3)))
    assert outcome(lost, t, p, quat, np.ones(3))["dropped"]
    # without a finger in the plan there, no contact is no drop (the object on a table)
    assert not outcome(lost, t, p, quat, np.ones(3), hand_active=t <= 0.5)["dropped"]
    sat = dict(sim, tau=np.ones((101, 3)))
    assert outcome(sat, t, p, quat, np.ones(3))["torque_saturated_fraction"] == 1.0


def test_plan_is_linear_between_frames_with_finite_difference_rates():
    t = np.array([0.0, 0.1, 0.3])
    x = np.array([[0.0, 1.0], [0.2, 1.0], [0.2, 0.0]])
    plan = Plan(t, x)
    x1, v1, _ = plan.at(0.05)
    assert np.allclose(x1, [0.1, 1.0]) and np.allclose(v1, [2.0, 0.0])
    x2, v2, a2 = plan.at(0.2)
    assert np.allclose(x2, [0.2, 0.5]) and np.allclose(v2, [0.0, -5.0])
    # the acceleration at the inner frame is the change of speed over the mean step
    assert np.allclose(plan.a[1], (np.array([0.0, -5.0]) - np.array([2.0, 0.0])) / 0.15)
    assert np.allclose(plan.at(-1.0)[0], x[0]) and np.allclose(plan.at(9.0)[0], x[-1])
    assert np.allclose(plan.at(9.0)[1], 0.0)


def test_track_is_pd_plus_the_planned_torque_inertia_and_bias():
    scene, q, tau = held_scene()
    t = np.array([0.0, 0.1, 0.2])
    Q = np.stack([q, q + 0.01, q + 0.03])
    ctl = Track(Plan(t, Q), Plan(t, np.stack([tau] * 3)), kp=np.full(len(q), 3.0),
                kd=np.full(len(q), 0.2), inertia=np.full(len(q), 0.5))
    scene.set_hand(q, np.full(len(q), 0.05))
    mujoco.mj_forward(scene.model, scene.data)
    got = ctl(0.1, scene)
    q_ref, qd_ref, qdd_ref = ctl.q.at(0.1)
    want = (3.0 * (q_ref - q) + 0.2 * (qd_ref - 0.05) + tau + 0.5 * qdd_ref
            + scene.hand_bias())
    assert np.allclose(got, want)
    assert np.allclose(q_ref, q + 0.01) and np.allclose(qdd_ref, (0.2 - 0.1) / 0.1)
    # the bias is MuJoCo's gravity and velocity forces on the joints, per coordinate
    assert np.allclose(scene.hand_bias(), scene.data.qfrc_bias[np.concatenate(scene.joint_dof)])


def limp(q: np.ndarray, duration: float) -> Track:
    """Fingers at q that neither press nor resist."""
    zero = np.zeros_like(q)
    t = np.array([0.0, duration])
    return Track(Plan(t, np.stack([q, q])), Plan(t, np.stack([zero, zero])), kp=zero, kd=zero,
                 inertia=zero)


def holding(q: np.ndarray, tau: np.ndarray, duration: float) -> Track:
    """Fingers at q pressing with tau, on a soft PD."""
    t = np.array([0.0, duration])
    return Track(Plan(t, np.stack([q, q])), Plan(t, np.stack([tau, tau])),
                 kp=np.full(len(q), 3.0), kd=np.full(len(q), 0.05), inertia=np.zeros(len(q)))


def test_the_object_is_held_while_the_grasp_settles_then_released():
    scene, q, _ = held_scene()
    sim = simulate(scene, limp(q, 1.0), 0.3, record_every=10, settle=0.5)
    # (the fall stops the run once the object passes the speed bound)
    assert sim["t"][0] == 0.0 and 0.05 < sim["t"][-1] <= 0.3
    assert str(sim["stop_reason"]).startswith("falling")
    # half a second of gravity without a squeeze has not moved it: it was held
    assert np.linalg.norm(sim["object_pos"][0] - CENTRE) < 1e-4
    # released, it falls through the limp fingers
    assert CENTRE[2] - sim["object_pos"][-1, 2] > 0.01


def test_a_falling_object_stops_the_run_and_is_reported_dropped():
    """Released from limp fingers it falls: the run stops once it falls faster than the
    bound with no finger on it (not metres later), and the outcome says dropped, falling,
    near where it left the plan."""
    from stages.lib.physics.loop import DROP_TIME, FALL_SPEED

    scene, q, _ = held_scene()
    t = np.array([0.0, 3.0])
    sim = simulate(scene, limp(q, 3.0), 3.0, record_every=10, settle=0.1)
    assert sim["t"][-1] < 0.5  # stopped, not three seconds of free fall
    assert float(sim["stop_time"]) == pytest.approx(sim["t"][-1])
    assert str(sim["stop_reason"]).startswith("falling at")
    plan_p = np.stack([CENTRE, CENTRE])
    res = outcome(sim, t, plan_p, np.stack([so3.identity()] * 2), np.ones(len(q)))
    assert res["stopped"] and res["dropped"] and not res["blow_up"] and not res["success"]
    assert res["cause"].startswith("dropped") and "run stopped" in res["cause"]
    # a fall of DROP_TIME at least, to FALL_SPEED at least; it ends within 0.1 m
    assert res["position_error_max"] < 0.1
    assert res["position_error_max"] >= 0.9 * max(0.5 * 9.81 * DROP_TIME**2, FALL_SPEED**2 / (2 * 9.81))


def test_a_blow_up_in_the_grasp_stops_the_run_and_names_it():
    """A spin no hand could give (a kick of 200 rad/s to the held sphere) stops the run at
    once: the outcome is a blow-up, not a slip measured after the fact."""
    scene, q, tau = held_scene()
    t = np.array([0.0, 1.0])
    ctl = holding(q, tau, 1.0)
    kicked = []

    def kick(time: float, sc: Scene) -> np.ndarray:
        if time > 0.1 and not kicked:
            sc.data.qvel[sc.object_dof + 3:sc.object_dof + 6] = [0.0, 0.0, 200.0]
            kicked.append(time)
        return ctl(time, sc)

    sim = simulate(scene, kick, 1.0, record_every=10, settle=0.1)
    assert kicked and sim["t"][-1] == pytest.approx(kicked[0], abs=2e-3)
    assert "turning at" in str(sim["stop_reason"])
    res = outcome(sim, t, np.stack([CENTRE, CENTRE]), np.stack([so3.identity()] * 2),
                  np.ones(len(q)))
    assert res["blow_up"] and not res["success"]
    assert res["cause"].startswith("blow-up at")


def test_a_quiet_run_is_not_stopped():
    scene, q, tau = held_scene()
    sim = simulate(scene, holding(q, tau, 0.3), 0.3, record_every=10, settle=0.1)
    assert "stop_reason" not in sim and sim["t"][-1] == pytest.approx(0.3)


@pytest.mark.parametrize("hand_name", ["dlr2", "karlsruhe"])
def test_the_scene_drives_the_hand_with_the_exported_hands_actuators(hand_name):
    """hand.xml and the simulation's scene share their actuators (stages.lib.hands.export)."""
    from stages.lib.hands.export import to_mjcf
    from tests.test_hand_kinematics import load_hand

    hand = load_hand(hand_name)
    exported = mujoco.MjModel.from_xml_string(to_mjcf(hand))
    spec = build_scene(hand, np.zeros(3), so3.identity(), Sphere(RADIUS), MASS,
                       0.4 * MASS * RADIUS**2 * np.eye(3), 0.8, np.array([0, 0, -9.81]),
                       None, CENTRE, so3.identity(), SETTINGS)
    m = spec.compile()
    assert m.nu == exported.nu == hand.nq
    for u in range(m.nu):
        assert m.actuator(u).name == exported.actuator(u).name
        assert m.joint(m.actuator_trnid[u, 0]).name == \
            exported.joint(exported.actuator_trnid[u, 0]).name
    for field in ("actuator_gear", "actuator_ctrlrange", "actuator_ctrllimited",
                  "actuator_forcerange", "actuator_dyntype", "actuator_gaintype",
                  "actuator_biastype", "actuator_gainprm", "actuator_biasprm"):
        assert np.array_equal(getattr(m, field), getattr(exported, field)), field


def test_the_contact_forces_read_at_once_are_mujocos_own():
    """Scene.finger_contacts reads every contact's force from the constraint forces at once:
    the same per finger as mj_contactForce contact by contact, and the penetration between
    hand geoms the same as the contacts' own distances."""
    scene, q, tau = held_scene()
    sim = simulate(scene, holding(q, tau, 0.2), 0.2, record_every=10, settle=0.1)
    assert "stop_reason" not in sim
    m, d = scene.model, scene.data
    want = np.zeros((len(scene.finger_geoms), 3))
    f6 = np.zeros(6)
    for k in range(d.ncon):
        c = d.contact[k]
        g = [int(c.geom1), int(c.geom2)]
        if scene.object_geom not in g:
            continue
        other = g[1] if g[0] == scene.object_geom else g[0]
        i = scene.geom_finger[other]
        if i < 0:
            continue
        mujoco.mj_contactForce(m, d, k, f6)
        f = c.frame.reshape(3, 3).T @ f6[:3]
        want[i] += f if g[1] == scene.object_geom else -f
    got, normal = scene.finger_contacts()
    assert np.abs(want).max() > 0.1  # the grasp presses
    assert np.allclose(got, want, rtol=1e-12, atol=1e-12)
    assert np.allclose(np.linalg.norm(normal, axis=1)[np.abs(want).max(1) > 0], 1.0)
    deepest = max((c[2] for c in scene.hand_contacts()), default=0.0)
    assert scene.hand_penetration() == pytest.approx(max(deepest, 0.0))


def test_a_plan_sampled_at_once_is_the_plan_at_each_time():
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.05, 0.2, 8)) - 0.1
    plan = Plan(t, rng.normal(size=(8, 3)))
    ts = np.concatenate([np.linspace(t[0] - 0.2, t[-1] + 0.2, 301), t])
    x, v, a = plan.sample(ts)
    for k, tk in enumerate(ts):
        xk, vk, ak = plan.at(float(tk))
        assert np.allclose(x[k], xk) and np.allclose(v[k], vk) and np.allclose(a[k], ak)


def test_track_on_the_step_grid_is_track_off_it():
    """The track controller samples its plan once on the simulation's step grid: at a grid
    time it gives what the plan gives there, and between grid times it still interpolates."""
    scene, q, tau = held_scene()
    t = np.array([0.0, 0.1, 0.25])
    Q = np.stack([q, q + 0.01, q - 0.02])
    ctl = Track(Plan(t, Q), Plan(t, np.stack([tau, 2 * tau, tau])), kp=np.full(len(q), 3.0),
                kd=np.full(len(q), 0.2), inertia=np.full(len(q), 0.5))
    dt = float(scene.model.opt.timestep)
    for time in (0.0, 37 * dt, 0.1, 0.1 + 1e-4, 0.2493, 0.3):
        q_ref, qd_ref, qdd_ref = ctl.q.at(time)
        got = ctl.reference(time, dt)
        assert np.allclose(got[0], q_ref) and np.allclose(got[1], qd_ref)
        assert np.allclose(got[2], ctl.tau.at(time)[0] + 0.5 * qdd_ref)


def test_the_quick_blow_up_bound_passes_what_the_full_check_would():
    from stages.lib.physics.loop import QUICK_BOUND, SPEED_MAX, blow_up

    lin = slice(0, 3)
    spin = np.array([False] * 3 + [True] * 4)
    # every component just under the quick bound: the object's speed is under the limit
    v = np.full(7, 0.999 * QUICK_BOUND)
    assert blow_up(v, lin, spin, False) is None
    # just over it on all three axes: the norm is over SPEED_MAX, found by the full check
    v[:3] = 1.001 * SPEED_MAX / np.sqrt(3.0)
    assert "object at" in blow_up(v, lin, spin, False)
    assert blow_up(np.full(7, np.nan), lin, spin, False).startswith("MuJoCo")
    assert blow_up(np.zeros(7), lin, spin, True).startswith("MuJoCo")


def test_keyframes_tile_in_rows_in_order():
    from stages.lib.physics.render import BACKGROUND, tile

    ims = [np.full((2, 3, 3), k, np.uint8) for k in range(8)]
    out = tile(ims, 3)
    assert out.shape == (6, 9, 3)
    assert [int(out[2 * (k // 3), 3 * (k % 3), 0]) for k in range(8)] == list(range(8))
    assert tuple(out[5, 8]) == BACKGROUND  # the last row's empty place
