"""Stage ``simulate``: the whole-hand plan executed in MuJoCo; see :mod:`.stage`."""
from stages.simulate.stage import run

__all__ = ["run"]
