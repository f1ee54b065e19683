"""Stage ``synthesis``: mechanism synthesis of 000 ("Step 2"); see :mod:`.stage`."""
from stages.synthesis.stage import run

__all__ = ["run"]
