"""Stage ``contacts``: the grasp's initial contacts, chosen or given; see :mod:`.stage`."""
from stages.contacts.stage import run

__all__ = ["run"]
