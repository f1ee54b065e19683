"""Stage ``whole_hand``: the whole-hand optimisation of 000 ("Step 3"); see :mod:`.stage`."""
from stages.whole_hand.stage import run

__all__ = ["run"]
