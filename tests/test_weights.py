"""Term weights: every weight names a term of its stage's cost. A misspelt or renamed term is
refused before anything runs (the config check) and by the cost itself, rather than switched
off by a default of 0."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from pipeline.errors import ConfigError
from stages.params import WEIGHT_NAMES

REPO = Path(__file__).resolve().parent.parent
STAGE_CONF = REPO / "conf" / "stage" / "default.yaml"


def _registries() -> dict[str, tuple[str, ...]]:
    from stages.floating.solve import TERM_NAMES as floating
    from stages.lib.mechanism.solve import TERM_NAMES as synthesis
    from stages.lib.whole_hand_model.solve import TERM_NAMES as whole_hand

    return {"floating": floating, "synthesis": synthesis, "whole_hand": whole_hand}


def test_the_plain_names_are_the_cost_registries():
    from stages.lib.floating_model import names, terms

    assert names.TERMS == tuple(terms.TERMS)
    assert set(names.PHYSICS) <= set(names.TERMS)
    assert {k: tuple(v) for k, v in WEIGHT_NAMES.items()} == _registries()


def test_the_plain_names_import_no_numerical_library():
    code = ("import sys, stages.params\n"
            "heavy = [m for m in ('numpy', 'scipy', 'pinocchio', 'coal', 'cvxpy', 'trimesh') "
            "if m in sys.modules]\n"
            "assert not heavy, heavy\n")
    res = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True,
                         text=True)
    assert res.returncode == 0, res.stderr


@pytest.mark.parametrize("stage", sorted(WEIGHT_NAMES))
def test_the_yaml_weights_are_exactly_the_registered_terms(stage):
    weights = OmegaConf.to_container(OmegaConf.load(STAGE_CONF)[stage]["weights"])
    assert set(weights) - set(WEIGHT_NAMES[stage]) == set(), "weights for no term"
    assert set(WEIGHT_NAMES[stage]) - set(weights) == set(), "terms without a weight"


def _floating_cost(weights):
    from stages.floating.solve import make_cost
    from stages.lib.geometry.shapes import Sphere
    from tests.test_floating_terms import random_model

    model, _ = random_model(Sphere(0.04), 0)
    return make_cost(model, weights, 1.0)


def _whole_hand_cost(weights):
    from stages.lib.whole_hand_model.solve import make_cost
    from tests.test_whole_hand_terms import random_problem

    model, _ = random_problem(0)
    return make_cost(model, weights)


def _synthesis_cost(weights):
    from stages.lib.mechanism.solve import make_cost

    return make_cost(weights, [])


COSTS = {"floating": _floating_cost, "whole_hand": _whole_hand_cost,
         "synthesis": _synthesis_cost}


@pytest.mark.parametrize("stage", sorted(COSTS))
def test_a_cost_refuses_a_weight_for_no_term(stage):
    weights = OmegaConf.to_container(OmegaConf.load(STAGE_CONF)[stage]["weights"])
    cost = COSTS[stage](weights)
    assert list(cost.terms) == list(WEIGHT_NAMES[stage])
    with pytest.raises(ValueError) as err:
        COSTS[stage]({**weights, "jointLimit": 1.0})
    msg = str(err.value)
    assert "'jointLimit'" in msg
    assert msg.endswith("allowed: " + ", ".join(WEIGHT_NAMES[stage]))


def _prepare(overrides):
    from pipeline.app import compose_config
    from pipeline.runner import prepare

    return prepare(compose_config(overrides))


@pytest.mark.parametrize("override,key,close", [
    ("+stage.floating.weights.tassk=1.0", "stage.floating.weights.tassk", "task"),
    ("+stage.whole_hand.weights.colision=1.0", "stage.whole_hand.weights.colision",
     "collision"),
    ("+stage.synthesis.weights.eeTargets=1.0", "stage.synthesis.weights.eeTargets",
     "eeTarget"),
])
def test_a_misspelt_weight_is_refused_before_anything_runs(override, key, close):
    with pytest.raises(ConfigError) as err:
        _prepare([override])
    assert err.value.key == key
    stage = key.split(".")[1]
    assert err.value.line().startswith(
        f"config error: {key}: unknown key; did you mean {close!r}?; allowed: "
        + ", ".join(sorted(WEIGHT_NAMES[stage])))


def test_a_misspelt_weight_without_plus_is_refused_at_composition():
    from pipeline.app import compose_config, explain

    with pytest.raises(Exception) as err:
        compose_config(["stage.floating.weights.tassk=1.0"])
    assert explain(err.value).startswith(
        "config error: stage.floating.weights.tassk: unknown key; did you mean 'task'?")


def test_the_default_weights_pass():
    _prepare(["task=translate"])
    _prepare(["task=egg_rotate", "hand=karlsruhe"])
