"""Each executability check refuses a plan that violates it, and only it: a held sphere
(three contacts, gravity) and a box pushed over a table, perturbed one way at a time."""
from __future__ import annotations

import numpy as np
import pytest

from stages.lib.floating_model.executability import executability
from stages.lib.floating_model.postprocess import postprocess
from stages.lib.floating_model.problem import FloatingModel, FloatingState
from stages.lib.floating_model.validity import check, exact_force_bound, exact_torque_bound
from stages.lib.geometry import so3
from stages.lib.geometry.shapes import Box, Sphere
from tests.physics import floating_executability

T, DT = 8, 0.05


def _model(shape, n_hand: int, n_env: int, goal_pos: np.ndarray) -> FloatingModel:
    q = np.tile(so3.identity(), (T, 1))
    frames = np.arange(T)
    return FloatingModel(
        shape=shape, mass=0.2, inertia=np.diag([1e-4, 1e-4, 1e-4]),
        gravity=np.array([0.0, 0.0, -9.81]), dt=DT, q_ref=q.copy(), n_hand=n_hand,
        n_env=n_env, mu=np.array([0.8] * n_hand + [0.4] * n_env), table_height=0.0,
        goal_frames=frames, goal_pos=goal_pos.copy(), goal_quat=q.copy(), rot_scale=0.05,
        ce_frames=np.zeros(0, dtype=np.int64), ce_point=np.zeros(3),
        ce_target=np.zeros((0, 3)), alpha=20.0, eta=1e-3, eps_f=1e-3, force_scale=1.962,
        held_frames=frames)


def _balanced(model: FloatingModel, r: np.ndarray) -> np.ndarray:
    """The plan with every contact active at ``r`` and forces from the exact programme."""
    L = model.layout
    N = model.N
    x = L.join(model.goal_pos, np.zeros((T, 3)), np.zeros((T, N, 3)),
               np.broadcast_to(r, (T, N, 3)).copy(), np.ones((T, N)))
    post = postprocess(model, x, exact_force_bound(model), exact_torque_bound(model))
    assert post.infeasible_frames == []
    return post.x


def _held_sphere() -> tuple[FloatingModel, np.ndarray]:
    sphere = Sphere(0.04)
    ang = np.radians([90.0, 210.0, 330.0])
    # below the equator, so the cones hold the weight without a squeeze
    d = np.stack([np.cos(ang), np.sin(ang), np.full(3, -0.5)], axis=1)
    r = sphere.project(0.04 * d / np.linalg.norm(d, axis=1, keepdims=True))[0]
    model = _model(sphere, 3, 0, np.zeros((T, 3)))
    return model, _balanced(model, r)


def _verdicts(model: FloatingModel, x: np.ndarray) -> dict:
    e = executability(model, x, model.goal_pos, model.goal_quat, np.ones(T, dtype=bool))
    v = check(model, x, model.goal_pos[-1], model.goal_quat[-1], exact=True)
    return {**e, **v}


def _arrays(model: FloatingModel, x: np.ndarray) -> tuple[dict, dict]:
    s = FloatingState(model, x)
    a = {"t": np.arange(T) * DT, "object_pos": s.p, "object_quat": s.q,
         "contact_c": s.c, "contact_force_world": s.f, "contact_pos_local": s.r,
         "contact_is_environment": model.is_env, "goal_pos": model.goal_pos,
         "goal_quat": model.goal_quat}
    meta = {"mass": model.mass, "inertia": model.inertia.tolist(),
            "gravity": model.gravity.tolist(), "contact_mu": model.mu.tolist()}
    return a, meta


def test_a_held_sphere_passes_every_check_by_the_stage_and_independently():
    model, x = _held_sphere()
    v = _verdicts(model, x)
    assert v["valid"] and v["valid_path"] and v["valid_contact_motion"] and v["valid_table"]
    a, meta = _arrays(model, x)
    assert floating_executability(a, meta, model.shape)["executable"]


def _edit(model: FloatingModel, x: np.ndarray, **arrays: np.ndarray) -> np.ndarray:
    L = model.layout
    v = {k: a.copy() for k, a in L.split(x).items()}
    for k, fn in arrays.items():
        v[k] = fn(v[k])
    return L.join(v["p"], v["delta"], v["f"], v["r"], v["c"])


def _only(v: dict, failing: str) -> None:
    checks = ("valid_path", "valid_contact_motion", "valid_table", "valid_balance",
              "valid_contacts", "valid_goal")
    assert [k for k in checks if not v[k]] == [failing], {k: v[k] for k in checks}


def test_the_object_off_its_commanded_path_is_refused():
    model, x = _held_sphere()

    def shift(p):
        p[4, 0] += 5e-3
        return p

    # the forces still balance (the shifted frame's accelerations change, so re-solve)
    model.held_frames = np.zeros(0, dtype=np.int64)
    moved = _edit(model, x, p=shift)
    post = postprocess(model, moved, exact_force_bound(model), exact_torque_bound(model))
    v = _verdicts(model, post.x)
    _only(v, "valid_path")
    assert v["path_position_frame"] == 4 and v["path_position_max"] == pytest.approx(5e-3)


def test_a_step_rotating_more_than_commanded_is_refused():
    model, x = _held_sphere()

    def turn(d):
        d[4] = np.radians(2.0) * np.array([0.0, 0.0, 1.0])  # within 3 deg of the path
        return d

    model.held_frames = np.zeros(0, dtype=np.int64)
    post = postprocess(model, _edit(model, x, delta=turn), exact_force_bound(model),
                       exact_torque_bound(model))
    v = _verdicts(model, post.x)
    _only(v, "valid_path")
    assert v["path_rotation_max_deg"] < 3.0 and v["step_rotation_excess_deg"] > 0.9


def test_a_jittering_contact_is_refused():
    model, x = _held_sphere()
    sphere = model.shape

    def jitter(r):
        # 3 mm over the surface and back: 60 mm/s, and a 3 mm reversal
        r[4, 0] = sphere.project(r[4, 0] + np.array([3e-3, 0.0, 0.0]))[0]
        return r

    post = postprocess(model, _edit(model, x, r=jitter), exact_force_bound(model),
                       exact_torque_bound(model))
    v = _verdicts(model, post.x)
    _only(v, "valid_contact_motion")
    assert v["contact_speed_max"] > 0.04 and v["contact_reversals"] == 1


def test_a_frame_missing_its_torque_is_refused():
    model, x = _held_sphere()

    def one_contact(c):
        c[3, 1:] = 0.0  # one contact cannot hold the sphere's weight off its line
        return c

    bad = _edit(model, x, c=one_contact)
    post = postprocess(model, bad, exact_force_bound(model), exact_torque_bound(model),
                       fallback=False)
    assert post.infeasible_frames == [3]
    v = _verdicts(model, post.x)
    _only(v, "valid_balance")


def _pushed_box(kinetic: bool, drive: bool = False) -> tuple[FloatingModel, np.ndarray]:
    """A box slid 20 mm along x over the table by one hand contact on its side; its four
    bottom corners on the table."""
    box = Box(np.array([0.03, 0.03, 0.03]))
    s = np.linspace(0.0, 1.0, T)
    prof = 10 * s**3 - 15 * s**4 + 6 * s**5
    pos = np.stack([0.02 * prof, np.zeros(T), np.full(T, 0.03)], axis=1)
    corners = np.array([[sx, sy, -0.03] for sx in (-0.03, 0.03) for sy in (-0.03, 0.03)])
    hand = np.array([[-0.03, 0.0, 0.0], [0.0, 0.03, 0.0], [0.0, -0.03, 0.0]])
    model = _model(box, 3, 4, pos)
    L = model.layout
    x = L.join(pos, np.zeros((T, 3)), np.zeros((T, 7, 3)),
               np.broadcast_to(np.vstack([hand, corners]), (T, 7, 3)).copy(), np.ones((T, 7)))
    post = postprocess(model, x, exact_force_bound(model), exact_torque_bound(model))
    if kinetic:
        assert post.infeasible_frames == []
        return model, post.x
    # the same motion with static friction only: what the force solve did before the table
    # was made kinetic (or worse, a table pushing the box along)
    v = {k: a.copy() for k, a in L.split(post.x).items()}
    env = model.is_env
    fz = v["f"][:, env, 2]
    v["f"][:, env, :2] = 0.0
    if drive:
        v["f"][:, env, 0] = 0.2 * fz  # along the slide: the table drives the box
    return model, L.join(v["p"], v["delta"], v["f"], v["r"], v["c"])


def test_a_table_that_only_resists_passes():
    model, x = _pushed_box(kinetic=True)
    v = _verdicts(model, x)
    assert v["valid"] and v["valid_table"] and v["table_slides"] > 0
    assert v["table_slides_kinetic"] == v["table_slides"] and v["table_power_max"] <= 1e-9
    a, meta = _arrays(model, x)
    assert floating_executability(a, meta, model.shape)["executable"]


@pytest.mark.parametrize("drive", [False, True], ids=["static while sliding", "driving"])
def test_table_friction_that_is_not_kinetic_is_refused(drive):
    model, x = _pushed_box(kinetic=False, drive=drive)
    e = executability(model, x, model.goal_pos, model.goal_quat, np.ones(T, dtype=bool))
    assert not e["valid_table"] and e["table_slides_kinetic"] < e["table_slides"]
    if drive:
        assert e["table_power_max"] > 1e-9
    a, meta = _arrays(model, x)
    assert not floating_executability(a, meta, model.shape)["executable"]


def test_table_slip_velocity_is_the_material_points_and_zero_when_rolling():
    """Slid along x, a bottom corner's material point moves with the box; a box rolling
    about a fixed edge on the table leaves the points on that edge where they are; a contact
    point moving over a box at rest moves no material point (the contact point's own path is
    not a slip)."""
    from stages.lib.floating_model.problem import table_slip_velocity

    model, x = _pushed_box(kinetic=True)
    s = FloatingState(model, x)
    v = table_slip_velocity(model, s)
    step = np.diff(model.goal_pos, axis=0) / DT
    for j in np.flatnonzero(model.is_env):
        assert np.allclose(v[:, j, :2], step[:, :2], atol=1e-9)
        assert np.all(v[:, j, 2] == 0.0)
    # rolling about the edge y = 0.03, z = 0 (the box's edge x in [-0.03, 0.03])
    box = Box(np.array([0.03, 0.03, 0.03]))
    ang = np.radians(np.linspace(0.0, 20.0, T))
    q = so3.from_axis_angle(np.array([1.0, 0.0, 0.0]), ang)
    edge_local = np.array([0.0, 0.03, -0.03])
    pos = np.array([0.0, 0.03, 0.0]) - so3.rotate(q, np.broadcast_to(edge_local, (T, 3)))
    model = _model(box, 0, 1, pos)
    model.goal_quat[:] = q
    model.q_ref[:] = q
    xr = model.layout.join(pos, np.zeros((T, 3)), np.zeros((T, 1, 3)),
                           np.broadcast_to(edge_local, (T, 1, 3)).copy(), np.ones((T, 1)))
    sr = FloatingState(model, xr)
    assert np.allclose(sr.w[:, 0], [0.0, 0.03, 0.0], atol=1e-12)  # the edge point stays put
    assert np.abs(table_slip_velocity(model, sr)).max() <= 1e-9
    # at rest, the contact point walks 10 mm along the bottom face: no slip
    model = _model(box, 0, 1, np.tile([0.0, 0.0, 0.03], (T, 1)))
    walk = np.stack([np.linspace(-0.005, 0.005, T), np.zeros(T), np.full(T, -0.03)], axis=1)
    xw = model.layout.join(model.goal_pos, np.zeros((T, 3)), np.zeros((T, 1, 3)),
                           walk[:, None, :], np.ones((T, 1)))
    sw = FloatingState(model, xw)
    assert np.ptp(sw.w[:, 0, 0]) > 9e-3
    assert np.abs(table_slip_velocity(model, sw)).max() <= 1e-12
