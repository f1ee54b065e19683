"""Stage ``grasp`` (``pipeline=grasp``): a grasp of the taxonomy closed by finger wrapping and
analysed; see :mod:`.stage`."""
from stages.grasp.stage import run

__all__ = ["run"]
