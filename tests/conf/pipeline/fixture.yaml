# @package _global_
# Test-only DAG (tests/fixture_stages): a -> b -> c.
pipeline:
  stages:
    a: {_target_: tests.fixture_stages.stage_a, needs: [], reads: [stage.a], summary: [value]}
    b: {_target_: tests.fixture_stages.stage_b, needs: [a], reads: [stage.b, stage.fail, stage.short], summary: [value]}
    c: {_target_: tests.fixture_stages.stage_c, needs: [b], reads: [stage.c, stage.fail, stage.short], summary: [value]}
  validators: []
stage:
  a: 1.0
  b: 2.0
  c: 3.0
  fail: none
  short: none
