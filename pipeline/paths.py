"""Where things are: the package's conf directory (installed with it), outputs, user files."""
from __future__ import annotations

from pathlib import Path

#: the checkout (or the site-packages folder the package is installed in)
REPO = Path(__file__).resolve().parent.parent
CONF_DIR = Path(__file__).resolve().parent / "conf"
MESH_DIR = CONF_DIR / "object" / "meshes"


def resolve_file(name: str) -> Path | None:
    """A user file: absolute, relative to the working directory, or to conf/object/meshes."""
    for cand in (Path(name), Path.cwd() / name, MESH_DIR / name, CONF_DIR / name):
        if cand.is_file():
            return cand.resolve()
    return None


def outputs_dir(outputs: str) -> Path:
    return Path(outputs).expanduser().resolve()
