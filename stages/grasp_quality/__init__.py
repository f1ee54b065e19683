"""Stage ``grasp_quality``: grasp quality, grasp forces and joint torques along the motion;
see :mod:`.stage`."""
from stages.grasp_quality.stage import run

__all__ = ["run"]
