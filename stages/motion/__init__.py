"""Stage ``motion``: the task expanded into goal poses at its time step; see :mod:`.stage`."""
from stages.motion.stage import run

__all__ = ["run"]
