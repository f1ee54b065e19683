"""The mechanism refinement's space of changed hands (stages.lib.hands.variation): the
designed hand at its centre, every change within its bound and exactly what it says, the
joints and drives untouched."""
from __future__ import annotations

import numpy as np
import pytest

from stages.lib.hands.morphology import random_hand
from stages.lib.hands.variation import SIZE_MIN, Bounds, HandSpace

BOUNDS = Bounds(link_length=0.003, base_position=0.002, axis_deg=3.0, tip_radius=0.001)


@pytest.fixture
def hand():
    return random_hand(np.random.default_rng(3))


def test_the_centre_of_the_space_is_the_designed_hand(hand):
    space = HandSpace(hand, BOUNDS)
    x = space.nominal()
    assert not space.changes(x)
    assert np.array_equal(space.offsets(x), np.zeros(space.dim))
    assert space.hand_at(x).to_dict() == hand.to_dict()


def test_every_coordinate_is_named_and_a_bound_of_zero_leaves_its_quantity_out(hand):
    k = [len(f.lengths) for f in hand.fingers]
    full = HandSpace(hand, BOUNDS)
    assert full.dim == sum(n + 3 + 2 * n + 1 for n in k) == len(set(full.names))
    only_links = HandSpace(hand, Bounds(link_length=0.003))
    assert only_links.dim == sum(k)
    assert all(".lengths[" in n for n in only_links.names)
    assert HandSpace(hand, Bounds()).dim == 0


def test_a_changed_hand_changes_exactly_its_offsets_within_the_bounds(hand):
    space = HandSpace(hand, BOUNDS)
    rng = np.random.default_rng(0)
    for _ in range(20):
        x = rng.uniform(0.0, 1.0, space.dim)
        d = dict(zip(space.names, space.offsets(x)))
        changed = space.hand_at(x)
        assert space.changes(x)
        for f0, f1 in zip(hand.fingers, changed.fingers):
            for i in range(len(f0.lengths)):
                step = d[f"{f0.name}.lengths[{i}]"]
                assert abs(step) <= BOUNDS.link_length
                assert f1.lengths[i] == pytest.approx(max(f0.lengths[i] + step, SIZE_MIN),
                                                      abs=1e-15)
                # the axis turned by the norm of its two tilts, and still a unit vector
                t = np.hypot(d[f"{f0.name}.axes[{i}].tilt1"], d[f"{f0.name}.axes[{i}].tilt2"])
                assert t <= np.hypot(BOUNDS.axis_deg, BOUNDS.axis_deg) + 1e-12
                angle = np.degrees(np.arccos(np.clip(f0.axes[i] @ f1.axes[i], -1.0, 1.0)))
                assert angle == pytest.approx(t, abs=1e-6)
                assert np.linalg.norm(f1.axes[i]) == pytest.approx(1.0, abs=1e-12)
            shift = np.array([d[f"{f0.name}.base_pos.{a}"] for a in "xyz"])
            assert np.all(np.abs(shift) <= BOUNDS.base_position)
            assert np.allclose(f1.base_pos, f0.base_pos + shift, atol=1e-15)
            assert f1.tip_radius == pytest.approx(f0.tip_radius + d[f"{f0.name}.tip_radius"],
                                                  abs=1e-15)
            # the mechanism is the same: joints, couplings, limits and drives
            for field in ("q_min", "q_max", "tau_max", "source", "ratio", "base_quat"):
                assert np.array_equal(getattr(f0, field), getattr(f1, field)), field
            assert f1.name == f0.name and f1.tip_surface == f0.tip_surface


def test_the_corners_of_the_space_are_the_bounds(hand):
    space = HandSpace(hand, BOUNDS)
    lo, hi = space.offsets(np.zeros(space.dim)), space.offsets(np.ones(space.dim))
    assert np.array_equal(lo, -space.scale) and np.array_equal(hi, space.scale)
    # outside [0, 1] is clipped to the bounds, as CMA-ES's bounded samples are
    assert np.array_equal(space.offsets(np.full(space.dim, 2.0)), hi)


def test_a_reference_hand_is_searched_by_its_controller_settings_only(hand):
    """The refine stage changes a designed hand only: a reference hand is built as it is."""
    from types import SimpleNamespace

    from omegaconf import OmegaConf

    from stages.refine.stage import Mechanism

    node = {"link_length": 0.003, "base_position": 0.0, "axis_deg": 0.0, "tip_radius": 0.0,
            "iterations": 10}
    said: list[str] = []
    for kind, searched in (("reference", False), ("designed", True)):
        ctx = SimpleNamespace(
            cfg=OmegaConf.create({"hand": {"kind": kind, "name": kind}}), log=said.append,
            inputs={"motion": SimpleNamespace(arrays=lambda: {})})
        ctx.cfg.stage = {"floating": {}, "whole_hand": {}}
        m = Mechanism.from_config(ctx, node, hand, None)
        if searched:
            assert m.space.dim == sum(len(f.lengths) for f in hand.fingers)
        else:
            assert m is None
    assert said == ["the reference hand is built as it is: its mechanism is not searched, "
                    "only the controller's settings"]
    assert Mechanism.from_config(SimpleNamespace(cfg=None), None, hand, None) is None
