"""The one build step pyproject.toml cannot declare: the configs live in ``conf/`` at the top
of the repository (beside ``pipeline/`` and ``stages/``, where a reader looks for them), and
an installed handdesign finds them inside its package, as ``pipeline/conf`` (see
``pipeline/paths.py``). A wheel's build copies them there; an editable install reads them
where they are."""
from __future__ import annotations

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

CONF = Path(__file__).resolve().parent / "conf"


class BuildPyWithConf(build_py):
    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):
            return
        target = Path(self.build_lib) / "pipeline" / "conf"
        for src in sorted(CONF.rglob("*")):
            if src.is_file() and "__pycache__" not in src.parts:
                dst = target / src.relative_to(CONF)
                dst.parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(src, dst)


setup(cmdclass={"build_py": BuildPyWithConf})
