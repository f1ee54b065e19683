"""The engine: Hydra entry point, config schema and validation, DAG, cache, Dask execution.

It knows no robotics. Stages are found through the DAG configuration (``conf/pipeline``).
"""
# First of all, before anything loads numpy: the floating point every stage computes with
# (pipeline/numerics.py).
from pipeline import numerics as _numerics

_numerics.pin()

import os as _os
import sys as _sys

if _sys.platform.startswith("linux"):
    # MuJoCo's offscreen renderer without a display (the simulated run's pictures): EGL,
    # read when MuJoCo is first imported, unless the environment chose a backend already
    _os.environ.setdefault("MUJOCO_GL", "egl")

from omegaconf import OmegaConf as _OmegaConf

if not _OmegaConf.has_resolver("eq"):
    # ${eq:a,b}: whether two config values are equal (used to switch DAG stages on a group)
    _OmegaConf.register_new_resolver("eq", lambda a, b: str(a) == str(b))
