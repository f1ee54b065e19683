"""Stage ``floating``: the floating-contact plan of 000 ("Step 1"); see :mod:`.stage`."""
from stages.floating.stage import run

__all__ = ["run"]
