"""The floating post-processing puts contacts on the surface without changing their normal,
also at an edge, where the surface point alone has a cone of normals."""
from __future__ import annotations

import numpy as np

from stages.lib.floating_model.postprocess import postprocess
from stages.lib.floating_model.problem import FloatingState
from stages.lib.geometry.shapes import Cylinder
from tests.test_floating_terms import random_model


def test_snapping_a_contact_at_a_rim_keeps_its_normal():
    shape = Cylinder(0.025, 0.045)
    model, x = random_model(shape, 0, n_env=0)
    L = model.layout
    v = {k: a.copy() for k, a in L.split(x).items()}
    # contact 0 half a millimetre outside the bottom rim, on the diagonal; contact 1 on the
    # side; both held
    diag = np.array([1.0, 0.0, -1.0]) / np.sqrt(2.0)
    v["r"][:, 0] = np.array([0.025, 0.0, -0.045]) + 5e-4 * diag
    v["r"][:, 1] = np.array([-0.0255, 0.0, 0.0])
    v["c"][:] = 1.0
    x = L.join(v["p"], v["delta"], v["f"], v["r"], v["c"])
    before = FloatingState(model, x)
    assert np.allclose(before.n_b[:, 0], diag)
    post = postprocess(model, x, 1e-3, 1e-4, fallback=False)
    after = FloatingState(model, post.x)
    # on the surface (to the snap's nanometre), with the normal the optimiser used
    assert np.all(np.abs(after.sd[:, :2]) <= 1e-8)
    assert np.allclose(after.n_b[:, 0], diag, atol=1e-9)
    assert np.allclose(after.n_b[:, 1], [-1.0, 0.0, 0.0], atol=1e-9)
    # the exact rim point alone would have taken the side's normal
    _, n_rim, _ = shape.project(np.array([0.025, 0.0, -0.045]))
    assert not np.allclose(n_rim, diag, atol=0.1)
