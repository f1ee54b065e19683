"""Stage ``refine``: CMA-ES over the controller's settings for success under perturbations;
see :mod:`.stage`."""
from stages.refine.stage import run

__all__ = ["run"]
