"""Stage ``fabricate``: the designed hand's printable parts, assembly and bill of materials,
checked against the hand model; see :mod:`.stage`."""
from stages.fabricate.stage import run

__all__ = ["run"]
