"""How a hand's config node becomes a hand: hand-wide values as the fingers' defaults, the
D-H hand's fingertip surface, default joint limits in radians whatever ``limits_deg`` says,
and the checks that accept every shipped hand and a DAG without one."""
from __future__ import annotations

import numpy as np
import pytest

from stages.lib.hands.morphology import A_MAX, Hand
from tests.test_hand_kinematics import load_hand

FINGER = {"base_pos": [0.0, 0.05, 0.0], "axes": [[0, 0, 1], [0, 1, 0]],
          "lengths": [0.05, 0.04]}


def test_hand_wide_limits_are_the_defaults_of_fingers_that_give_none():
    hand = Hand.from_dict({"name": "h", "tau_max": 0.3, "v_max": 2.5, "tip_radius": 0.02,
                           "link_radius": 0.004, "fingers": [
                               dict(FINGER), dict(FINGER, tau_max=[0.9, 0.8])]})
    a, b = hand.fingers
    assert np.allclose(a.tau_max, 0.3) and np.allclose(b.tau_max, [0.9, 0.8])
    assert np.allclose(a.v_max, 2.5) and np.allclose(b.v_max, 2.5)
    assert np.allclose(a.a_max, A_MAX)
    assert a.tip_radius == b.tip_radius == 0.02 and a.link_radius == 0.004


def test_a_missing_joint_limit_is_half_a_turn_even_with_limits_in_degrees():
    hand = Hand.from_dict({"name": "h", "fingers": [
        dict(FINGER, limits_deg=True, q_max=[90.0, 45.0])]})
    f = hand.fingers[0]
    assert np.allclose(f.q_min, -np.pi) and np.allclose(f.q_max, np.radians([90.0, 45.0]))


def test_the_dh_hand_takes_its_tip_surface():
    from omegaconf import OmegaConf

    from pipeline.paths import CONF_DIR
    from stages.lib.hands.reference import load

    cfg = OmegaConf.to_container(OmegaConf.load(CONF_DIR / "hand" / "human.yaml"))
    assert {f.tip_surface for f in load_hand("human").fingers} == {"hemisphere"}
    assert {f.tip_surface for f in load(dict(cfg, tip_surface="sphere")).fingers} == {"sphere"}


@pytest.mark.parametrize("overrides", [["pipeline=floating_grasp", "hand=dlr2"],
                                       ["pipeline=floating_grasp"]])
def test_a_dag_without_a_hand_stage_takes_any_hand(overrides):
    from pipeline.app import compose_config
    from pipeline.runner import prepare

    prepare(compose_config(overrides))


@pytest.mark.parametrize("overrides,key", [
    (["hand=dlr2", "hand.stage=synthesis"], "hand.stage"),
    (["hand=dlr2", "+hand.tip_radius=0.01"], "hand.tip_radius"),
    (["hand=karlsruhe", "hand.fingers.0.q_max=[90,90,370]"], "hand.fingers[0].q_max[2]"),
])
def test_check_hand_names_the_key(overrides, key):
    from pipeline.app import compose_config
    from pipeline.errors import ConfigError
    from stages.lib.hands.validate import check_hand

    with pytest.raises(ConfigError) as err:
        check_hand(compose_config(overrides))
    assert err.value.line().startswith(f"config error: {key}: "), err.value.line()
