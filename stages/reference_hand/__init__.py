"""Stage ``reference_hand``: an existing hand in place of mechanism synthesis; see
:mod:`.stage`."""
from stages.reference_hand.stage import run

__all__ = ["run"]
