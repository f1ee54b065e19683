"""Stage ``shared_hand``: one hand designed for several tasks, in this task's run; see
:mod:`.stage`."""
from stages.shared_hand.stage import run

__all__ = ["run"]
