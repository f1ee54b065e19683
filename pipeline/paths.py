"""Where things are: the configs, outputs, user files."""
from __future__ import annotations

from pathlib import Path

_HERE = Path(__file__).resolve().parent
#: the checkout (or the site-packages folder the package is installed in)
REPO = _HERE.parent
#: the configs: ``conf/`` at the top of the checkout; an installed wheel has them inside
#: its package (``setup.py`` copies them there)
CONF_DIR = _HERE / "conf" if (_HERE / "conf").is_dir() else REPO / "conf"
MESH_DIR = CONF_DIR / "object" / "meshes"


def resolve_file(name: str) -> Path | None:
    """A user file: absolute, relative to the working directory, or to conf/object/meshes."""
    for cand in (Path(name), Path.cwd() / name, MESH_DIR / name, CONF_DIR / name):
        if cand.is_file():
            return cand.resolve()
    return None


def outputs_dir(outputs: str) -> Path:
    return Path(outputs).expanduser().resolve()
