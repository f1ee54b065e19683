"""Pinned floating point: the same inputs give bit-identical numbers on any x86-64 with AVX2.

Two libraries choose their floating-point kernels from the CPU at run time, and either choice
changes the last digits of what the stages compute (and an iterative solve, or a design loop's
discrete choice, can amplify a last digit into another result):

- numpy dispatches its SIMD loops (exp, log, sin, cos, reductions, sorts) at import: AVX2/FMA3
  (``X86_V3``) on most current CPUs, AVX-512 (``X86_V4``, ``AVX512_ICL``, ``AVX512_SPR``) where
  the CPU has it. ``NPY_DISABLE_CPU_FEATURES`` switches the AVX-512 families off, so every
  machine with AVX2 runs the ``X86_V3`` loops.
- OpenBLAS (one copy in numpy, one in scipy) picks its GEMM/TRSM kernels when it is loaded:
  Haswell, Zen, SkylakeX, Cooperlake, SapphireRapids, ... ``OPENBLAS_CORETYPE=Haswell`` pins
  the AVX2 kernels wherever the CPU has AVX2 and FMA; one BLAS thread fixes how sums are split.

Both are read once, when the library is loaded, so :func:`pin` runs before numpy is imported
(``pipeline/__init__.py`` calls it first). Child processes (Dask workers, subprocesses) inherit
the pinned environment. ``HANDDESIGN_NUMERICS=native`` leaves the CPU's own choice (faster on
AVX-512 machines, not reproducible across machines); :func:`state` says what a process really
runs with, and that goes into every cache key, so entries computed with other kernels are never
mistaken for each other.
"""
from __future__ import annotations

import os
import platform
import sys
from contextlib import contextmanager
from functools import lru_cache
from pathlib import Path
from typing import Any, Iterator, MutableMapping

from pipeline.errors import ConfigError

#: the environment variable that switches the pins off (``native``) or on (``pinned``, default)
MODE_ENV = "HANDDESIGN_NUMERICS"
MODES = ("pinned", "native")

#: numpy's dispatch targets above AVX2: numpy 2.4 groups them as below; before 2.4 each
#: AVX-512 family has its own name (naming one a build does not dispatch draws a warning)
NUMPY_ABOVE_AVX2 = ("X86_V4", "AVX512_ICL", "AVX512_SPR")
NUMPY_ABOVE_AVX2_BEFORE_2_4 = ("AVX512F", "AVX512CD", "AVX512_KNL", "AVX512_KNM", "AVX512_SKX",
                               "AVX512_CLX", "AVX512_CNL", "AVX512_ICL", "AVX512_SPR")
#: the OpenBLAS kernels pinned where the CPU has AVX2 and FMA
OPENBLAS_CORE = "Haswell"
#: one thread in every numeric library: a threaded BLAS splits long sums differently
THREADS = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


#: the variables recorded in :func:`machine`, as they were before :func:`pin` and after
_RECORDED = ("NPY_DISABLE_CPU_FEATURES", "OPENBLAS_CORETYPE", "OPENBLAS_NUM_THREADS",
             "OMP_NUM_THREADS", MODE_ENV)
_BEFORE: dict[str, str] = {}
#: what :func:`pin` set in this process (for its children, whatever os.environ says later)
_PINNED: dict[str, str] = {}


def mode(environ: MutableMapping[str, str] | None = None) -> str:
    """``pinned`` or ``native``; ConfigError (one line, exit code 2 at the entry points) for
    anything else."""
    env = os.environ if environ is None else environ
    value = env.get(MODE_ENV, "pinned").strip().lower() or "pinned"
    if value not in MODES:
        raise ConfigError(MODE_ENV, "pinned (the default) or native", value)
    return value


@lru_cache(maxsize=1)
def _cpuinfo() -> tuple[frozenset[str], str]:
    """The CPU's feature flags and model name as Linux lists them (empty where
    /proc/cpuinfo is absent); read once per process."""
    flags: frozenset[str] = frozenset()
    model = ""
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as f:
            for line in f:
                if line.startswith("flags") and not flags:
                    flags = frozenset(line.partition(":")[2].split())
                elif line.startswith("model name") and not model:
                    model = line.partition(":")[2].strip()
                if flags and model:
                    break
    except OSError:
        pass
    return flags, model


def cpu_flags() -> frozenset[str]:
    return _cpuinfo()[0]


def numpy_above_avx2() -> tuple[str, ...]:
    """The AVX-512 dispatch names of the installed numpy, read without importing it."""
    from importlib import metadata

    try:
        major, minor = (int(p) for p in metadata.version("numpy").split(".")[:2])
    except (metadata.PackageNotFoundError, ValueError):
        return NUMPY_ABOVE_AVX2
    return NUMPY_ABOVE_AVX2 if (major, minor) >= (2, 4) else NUMPY_ABOVE_AVX2_BEFORE_2_4


def _is_x86() -> bool:
    return platform.machine().lower() in ("x86_64", "amd64")


def pinned_environment(environ: MutableMapping[str, str], flags: frozenset[str]) -> dict[str, str]:
    """The variables :func:`pin` sets, given the current environment and the CPU's flags.

    The AVX-512 families are added to what the environment already disables (a user, or a
    test emulating a CPU without AVX2, may switch off more; never fewer). OpenBLAS is pinned
    to its Haswell kernels only where the CPU can run them: on an older CPU it keeps its own
    choice, and :func:`state` reports that this machine cannot be pinned."""
    out = dict(THREADS)
    if not _is_x86():
        return out
    disabled = environ.get("NPY_DISABLE_CPU_FEATURES", "").replace(",", " ").split()
    extra = [f for f in numpy_above_avx2() if f not in disabled]
    out["NPY_DISABLE_CPU_FEATURES"] = " ".join(disabled + extra)
    if {"avx2", "fma"} <= flags:
        out["OPENBLAS_CORETYPE"] = OPENBLAS_CORE
    return out


def pin(environ: MutableMapping[str, str] | None = None) -> bool:
    """Sets the pinned environment (unless ``HANDDESIGN_NUMERICS=native``); True when it came
    in time for this process, i.e. before numpy was loaded."""
    env = os.environ if environ is None else environ
    if environ is None:
        _BEFORE.update({k: os.environ.get(k, "") for k in _RECORDED})
    try:
        native = mode(env) == "native"
    except ConfigError:
        native = False  # pinned all the same; the entry points refuse the value in one line
    if native:
        if environ is None:
            _PINNED.clear()
            _PINNED[MODE_ENV] = "native"
        return False
    pinned = pinned_environment(env, cpu_flags())
    env.update(pinned)
    if environ is None:
        _PINNED.clear()
        _PINNED.update(pinned)
    return "numpy" not in sys.modules


def for_children() -> dict[str, str]:
    """The variables :func:`pin` set in this process, for a child that must compute as this
    process does even where os.environ changed since (a Dask nanny's worker process)."""
    return dict(_PINNED)


@contextmanager
def children_pinned() -> Iterator[dict[str, str]]:
    """os.environ holds :func:`for_children` for as long as the block runs (restored after):
    for code that reads the environment to start processes (Dask's nannies read theirs from
    os.environ first, their config second)."""
    pinned = for_children()
    saved = {k: os.environ.get(k) for k in pinned}
    os.environ.update(pinned)
    try:
        yield pinned
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _numpy_simd() -> list[str]:
    """numpy's dispatch targets this process runs (those above its baseline)."""
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    except ImportError:  # numpy < 2
        from numpy.core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    return [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]


def load_scipy_blas() -> None:
    """Load scipy's BLAS into the process: the library its wheel ships beside the package
    (``scipy.libs/``), which is what ``import scipy.linalg`` loads, at a hundredth of the
    import's cost; a scipy built against another BLAS is imported."""
    import ctypes
    from importlib.util import find_spec

    spec = find_spec("scipy")
    libs = Path(spec.origin).parent.with_name("scipy.libs") if spec and spec.origin else None
    found = sorted(libs.glob("libscipy_openblas*.so*")) if libs and libs.is_dir() else []
    try:
        ctypes.CDLL(str(found[0]))
    except (IndexError, OSError):
        import scipy.linalg  # noqa: F401


def _blas() -> list[dict[str, Any]]:
    import numpy  # noqa: F401  (loads numpy's OpenBLAS)
    from threadpoolctl import threadpool_info

    load_scipy_blas()

    return sorted(({"library": os.path.basename(i.get("filepath", "")).split("-")[0],
                    "api": i.get("internal_api", ""), "version": i.get("version", ""),
                    "core": i.get("architecture", "")} for i in threadpool_info()
                   if i.get("user_api") == "blas"), key=lambda d: (d["library"], d["core"]))


@lru_cache(maxsize=1)
def state() -> dict[str, Any]:
    """What this process computes with: the part of the environment that moves the numbers.

    ``reproducible`` is True where the pins hold: numpy below AVX-512 and every OpenBLAS on
    its Haswell kernels. It goes into the cache keys (:func:`key`)."""
    import numpy

    simd = _numpy_simd()
    blas = _blas()
    cores = sorted({b["core"] for b in blas})
    above = [f for f in simd if f in NUMPY_ABOVE_AVX2 + NUMPY_ABOVE_AVX2_BEFORE_2_4]
    return {"mode": mode(), "numpy": numpy.__version__, "numpy_simd": simd,
            "blas": blas, "reproducible": _is_x86() and not above and cores == [OPENBLAS_CORE]}


def key() -> dict[str, Any]:
    """The numerics part of a cache key: the kernels, not the machine (an AVX-512 machine
    pinned to the AVX2 kernels shares its entries with an AVX2 machine)."""
    s = state()
    return {"numpy_simd": s["numpy_simd"], "blas_core": sorted({b["core"] for b in s["blas"]})}


def machine() -> dict[str, Any]:
    """The machine itself, for the record (meta.json, baselines): not part of any key."""
    flags, model = _cpuinfo()
    wanted = ("avx", "avx2", "fma", "avx512f", "avx512_bf16", "avx512_fp16", "amx_tile")
    return {"cpu": model or platform.processor(), "arch": platform.machine(),
            "cores": os.cpu_count(), "cpu_flags": [f for f in wanted if f in flags],
            "python": platform.python_version(),
            "env": {k: os.environ.get(k, "") for k in _RECORDED},
            "env_before_pin": dict(_BEFORE)}


def environment() -> dict[str, Any]:
    """The record a cache entry and a baseline keep: the numerics in force and the machine."""
    return {**state(), "machine": machine()}
