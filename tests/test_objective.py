"""The objective a sweep optimises: ``objective=<stage>.<metric>``, checked before anything
runs, and its value (the worst one in the sweeper's direction when the run has none)."""
from __future__ import annotations

import math

import pytest
from omegaconf import OmegaConf

from pipeline import objective
from pipeline.app import precheck, sweeper_params_as_overrides
from pipeline.errors import ConfigError
from tests.conftest import TEST_CONF

STAGES = ["motion", "floating", "synthesis", "whole_hand"]


def _container(explicit=None, default="synthesis.joints_total") -> dict:
    return {"objective": explicit, "pipeline": {"objective": default}}


def test_an_objective_names_a_selected_stage():
    assert objective.resolve(_container("floating.cost"), STAGES, STAGES[:2]) == "floating.cost"
    assert objective.resolve(_container(), STAGES, STAGES) == "synthesis.joints_total"


@pytest.mark.parametrize("name,says", [
    ("synthsis.joints_total", "unknown stage 'synthsis'; did you mean 'synthesis'?"),
    ("whole_hand.cost", "stage 'whole_hand' is not run"),
    ("joints_total", "<stage>.<metric>"),
])
def test_a_bad_objective_is_one_line_listing_the_stages(name, says):
    with pytest.raises(ConfigError) as err:
        objective.resolve(_container(name), STAGES, STAGES[:3])
    assert err.value.key == "objective" and says in err.value.line()
    assert "motion, floating, synthesis" in err.value.line()


def test_the_default_applies_only_where_its_stage_runs():
    # a run that stops before the hand has no default objective...
    assert objective.resolve(_container(), STAGES, STAGES[:2]) is None
    assert objective.resolve(_container(default=None), STAGES, STAGES) is None
    # ...which an optimising sweep refuses before it starts
    with pytest.raises(ConfigError, match="stage 'synthesis' is not run"):
        objective.resolve(_container(), STAGES, STAGES[:2], required=True)
    with pytest.raises(ConfigError, match="an optimising sweeper needs objective="):
        objective.resolve(_container(default=None), STAGES, STAGES, required=True)


METRICS = {"synthesis": {"joints_total": 9, "valid": True, "cost": float("nan"),
                         "status": "ok"}}


@pytest.mark.parametrize("name,states,want,worst", [
    ("synthesis.joints_total", {"synthesis": "cached"}, 9.0, False),
    ("synthesis.valid", {"synthesis": "computed"}, 1.0, False),
    ("synthesis.joints_total", {"synthesis": "failed"}, None, True),
    ("synthesis.cost", {"synthesis": "computed"}, None, True),
    ("synthesis.status", {"synthesis": "computed"}, None, True),
    ("synthesis.joint_total", {"synthesis": "computed"}, None, True),
])
@pytest.mark.parametrize("maximize", [False, True])
def test_the_value_is_the_metric_or_the_worst_in_the_direction(name, states, want, worst,
                                                               maximize):
    got, why = objective.value(METRICS, states, name, maximize)
    if worst:
        assert got == (-math.inf if maximize else math.inf) and why
    else:
        assert got == want and why == ""


def test_a_missing_metric_names_the_closest_one():
    _, why = objective.value(METRICS, {"synthesis": "computed"}, "synthesis.joint_total")
    assert "did you mean 'joints_total'?" in why and "valid" in why


@pytest.mark.parametrize("sweeper,maximize", [
    ({"_target_": "optuna", "direction": "minimize"}, False),
    ({"_target_": "optuna", "direction": "maximize"}, True),
    ({"_target_": "optuna", "direction": ["maximize"]}, True),
    ({"_target_": "nevergrad", "optim": {"maximize": True}}, True),
    ({"_target_": "basic"}, False),
])
def test_the_direction_is_the_sweepers(sweeper, maximize):
    assert objective.maximizing(OmegaConf.create(sweeper)) is maximize


def test_sweeper_params_become_plain_overrides():
    args = ["-m", "hydra.sweeper.params.stage.b=interval(1,4)", "hydra.sweeper.n_trials=4",
            "stage.c=3"]
    assert sweeper_params_as_overrides(args) == ["-m", "stage.b=interval(1,4)",
                                                 "hydra.sweeper.n_trials=4", "stage.c=3"]


FIXTURE = [f"hydra.searchpath=[file://{TEST_CONF}]", "pipeline=fixture"]


@pytest.mark.parametrize("args,line", [
    (["objective=d.value"], "config error: objective: unknown stage 'd'; allowed: a, b, c"),
    (["objective=c.value", "until=b"], "config error: objective: stage 'c' is not run"),
    ([], "config error: objective: an optimising sweeper needs objective=<stage>.<metric>"),
    (["objective=c.value", "stage.bb=interval(1,4)"], "config error: stage.bb: unknown key "
                                                       "'stage.bb'; did you mean 'b'?"),
    (["objective=c.value", "task.mu=-1"], "config error: task.mu: must be > 0"),
])
def test_an_optimising_sweep_is_checked_before_it_starts(tmp_path, capsys, monkeypatch, args,
                                                         line):
    monkeypatch.setenv("PIPELINE_STAGE_PACKAGES", "tests.fixture_stages")
    out = tmp_path / "outputs"
    code = precheck(["-m", "hydra/sweeper=optuna", f"paths.outputs={out}", *FIXTURE,
                     *sweeper_params_as_overrides(args)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith(line), err
    assert not out.exists()


def test_a_good_optimising_sweep_passes_the_check(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("PIPELINE_STAGE_PACKAGES", "tests.fixture_stages")
    code = precheck(["-m", "hydra/sweeper=optuna", f"paths.outputs={tmp_path / 'o'}",
                     *FIXTURE, "objective=c.value", "stage.b=interval(1,4)"])
    assert code == 0, capsys.readouterr().err
