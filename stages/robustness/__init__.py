"""Stage ``robustness``: the plan's simulated success over a perturbation set; see
:mod:`.stage`."""
from stages.robustness.stage import run

__all__ = ["run"]
