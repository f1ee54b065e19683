"""The pinned numerics (pipeline/numerics.py): what is set, what a process runs with, and that
every kind of process the pipeline starts (a child, a Dask worker) computes with the same
kernels whatever the environment asked for."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from pipeline import numerics
from pipeline.errors import ConfigError
from tests.conftest import REPO, env_with

AVX2 = {"avx2", "fma"} <= numerics.cpu_flags() and numerics._is_x86()
needs_avx2 = pytest.mark.skipif(not AVX2, reason="the pins hold on x86-64 with AVX2")


def test_the_pinned_environment_switches_avx512_off_and_pins_openblas_where_avx2_runs():
    env = numerics.pinned_environment({}, frozenset({"avx", "avx2", "fma"}))
    if numerics._is_x86():
        assert set(numerics.numpy_above_avx2()) <= set(env["NPY_DISABLE_CPU_FEATURES"].split())
        assert env["OPENBLAS_CORETYPE"] == "Haswell"
    assert env["OPENBLAS_NUM_THREADS"] == env["OMP_NUM_THREADS"] == "1"


def test_what_the_environment_disables_is_kept_and_an_old_cpu_keeps_its_blas():
    env = numerics.pinned_environment({"NPY_DISABLE_CPU_FEATURES": "X86_V3"},
                                      frozenset({"avx"}))
    if not numerics._is_x86():
        pytest.skip("x86-64 only")
    disabled = env["NPY_DISABLE_CPU_FEATURES"].split()
    assert disabled[0] == "X86_V3" and "X86_V4" in disabled or "AVX512F" in disabled
    # no AVX2: the Haswell kernels would not run, so OpenBLAS keeps its own choice
    assert "OPENBLAS_CORETYPE" not in env


def test_native_leaves_the_environment_alone_and_a_wrong_mode_is_refused():
    env = {"HANDDESIGN_NUMERICS": "native", "OPENBLAS_CORETYPE": "Zen"}
    assert numerics.pin(env) is False
    assert env == {"HANDDESIGN_NUMERICS": "native", "OPENBLAS_CORETYPE": "Zen"}
    with pytest.raises(ConfigError, match="HANDDESIGN_NUMERICS: pinned"):
        numerics.mode({"HANDDESIGN_NUMERICS": "fast"})
    # a wrong value still pins (nothing computes unpinned before the entry point refuses it)
    env = {"HANDDESIGN_NUMERICS": "fast"}
    numerics.pin(env)
    assert env["OPENBLAS_NUM_THREADS"] == "1"


def test_a_wrong_mode_is_bad_input_at_the_command_line(tmp_path):
    out = tmp_path / "out"
    res = subprocess.run([sys.executable, "-m", "pipeline", "task=translate",
                          f"paths.outputs={out}"], cwd=REPO, capture_output=True, text=True,
                         env=env_with(HANDDESIGN_NUMERICS="fast"), timeout=120)
    assert res.returncode == 2
    assert res.stderr.strip().splitlines() == [
        "config error: HANDDESIGN_NUMERICS: pinned (the default) or native (got 'fast')"]
    assert not out.exists()


@needs_avx2
def test_this_process_is_pinned():
    """conftest imports the engine before anything loads numpy: the tests compute as the
    pipeline does."""
    s = numerics.state()
    assert s["reproducible"], s
    assert not set(s["numpy_simd"]) & set(numerics.NUMPY_ABOVE_AVX2)
    assert {b["core"] for b in s["blas"]} == {"Haswell"}


_KEY = ("import pipeline, json; from pipeline import numerics; "
        "print(json.dumps([numerics.key(), numerics.state()['reproducible']]))")


@needs_avx2
@pytest.mark.parametrize("env", [
    {"OPENBLAS_CORETYPE": "Sandybridge", "OPENBLAS_NUM_THREADS": "2"},
    {"OPENBLAS_CORETYPE": "Zen", "NPY_DISABLE_CPU_FEATURES": "AVX512_SPR"},
    {"OMP_NUM_THREADS": "2", "PYTHONHASHSEED": "3"},
], ids=["sandybridge", "zen", "threads"])
def test_a_child_computes_with_the_pinned_kernels_whatever_its_environment_asks(env):
    res = subprocess.run([sys.executable, "-c", _KEY], cwd=REPO, capture_output=True,
                         text=True, env=env_with(**env), timeout=120)
    key, reproducible = json.loads(res.stdout)
    assert reproducible and key == numerics.key(), res.stdout + res.stderr


@needs_avx2
def test_native_computes_with_the_kernels_asked_for_and_keys_apart():
    res = subprocess.run([sys.executable, "-c", _KEY], cwd=REPO, capture_output=True,
                         text=True, timeout=120,
                         env=env_with(HANDDESIGN_NUMERICS="native",
                                      OPENBLAS_CORETYPE="Sandybridge",
                                      NPY_DISABLE_CPU_FEATURES="X86_V3"))
    key, reproducible = json.loads(res.stdout)
    assert not reproducible
    assert key == {"numpy_simd": [], "blas_core": ["Sandybridge"]}
    assert key != numerics.key()  # another cache key: never mistaken for pinned entries


@needs_avx2
def test_a_dask_worker_is_pinned_even_when_the_environment_changed_since(monkeypatch):
    from pipeline.cluster import dask_client

    # changed after this process pinned itself: the worker still gets the pins
    monkeypatch.setenv("OPENBLAS_CORETYPE", "Sandybridge")
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "2")
    with dask_client(None, 1) as client:
        s = client.submit(numerics.state, pure=False).result()
    assert s["reproducible"], s
    assert s["numpy_simd"] == numerics.state()["numpy_simd"]
    assert {b["core"] for b in s["blas"]} == {"Haswell"}


def test_the_record_names_the_kernels_and_the_machine():
    env = numerics.environment()
    assert env["mode"] in numerics.MODES and env["blas"] and "numpy_simd" in env
    assert env["machine"]["cores"] >= 1 and "env_before_pin" in env["machine"]
