"""The physics of a plan, checked from its artifact arrays alone (independently of the
stage's own metrics): Newton-Euler, contacts on the surface and in their friction cones,
nothing from lifted contacts, table contacts on the table, the goal reached."""
from __future__ import annotations

from typing import Any

import numpy as np

from stages.geometry import so3


def assert_plan_physics(a: dict[str, np.ndarray], meta: dict[str, Any], shape: Any) -> None:
    m, I, g = meta["mass"], np.asarray(meta["inertia"]), np.asarray(meta["gravity"])
    t, p, q = a["t"], a["object_pos"], a["object_quat"]
    dt = t[1] - t[0]
    c, f, r = a["contact_c"], a["contact_force_world"], a["contact_pos_local"]
    env = a["contact_is_environment"]
    assert set(np.unique(c)) <= {0.0, 1.0}  # snapped
    # Newton-Euler with the object at rest before and after the plan
    pad = np.vstack([p[:1], p, p[-1:]])
    acc = (pad[2:] - 2 * pad[1:-1] + pad[:-2]) / dt**2
    applied = c[..., None] * f
    lin = applied.sum(axis=1) + m * g - m * acc
    qpad = np.vstack([q[:1], q, q[-1:]])
    phi = so3.log(so3.mul(so3.conj(qpad[:-1]), qpad[1:]))  # body rotation of each step
    w_body = (phi[1:] + phi[:-1]) / (2 * dt)
    wd_body = (phi[1:] - phi[:-1]) / dt**2
    Ldot = wd_body @ I.T + np.cross(w_body, w_body @ I.T)
    arm = so3.rotate(q[:, None, :], r)
    ang = np.cross(arm, applied).sum(axis=1) - so3.rotate(q, Ldot)
    gn = np.linalg.norm(g)
    fb = 0.01 * m * gn if gn > 0 else 1e-3
    assert np.linalg.norm(lin, axis=1).max() <= fb
    assert np.linalg.norm(ang, axis=1).max() <= fb * shape.bounding_radius()
    # active contacts on the surface, inside their friction cones; inactive ones carry nothing
    active = c > 0.5
    sd = shape.signed_distance(r)
    assert np.abs(sd[active]).max() <= 1e-3
    n_world = so3.rotate(q[:, None, :], shape.project(r)[1])
    axis = np.where(env[None, :, None], np.array([0.0, 0.0, 1.0]), -n_world)
    mu = np.asarray(meta["contact_mu"])[None, :]
    fn = np.einsum("tja,tja->tj", f, axis)
    ft = np.linalg.norm(f - fn[..., None] * axis, axis=-1)
    assert np.all(fn[active] >= -1e-9)
    assert np.all(ft[active] <= mu.repeat(len(t), 0)[active] * fn[active] + 1e-6)
    assert np.linalg.norm(applied, axis=-1)[~active].max(initial=0.0) <= 1e-3
    if env.any():  # table contacts on the table
        h = meta["table_height"]
        wz = p[:, None, 2] + arm[..., 2]
        assert np.abs(wz - h)[active & env[None, :]].max(initial=0.0) <= 1e-3
    # the goal is reached
    assert np.linalg.norm(p[-1] - a["goal_pos"][-1]) <= 2e-3
    assert np.degrees(so3.quatdist(q[-1], a["goal_quat"][-1])) <= 2.0
