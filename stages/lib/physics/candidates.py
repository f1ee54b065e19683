"""A mechanism refinement's candidate: a changed hand with the designed hand's plan re-fitted
to it (stages.lib.whole_hand_model.plan.refit), as a Setup the trials run; or, where the
re-fitted plan misses a bar, the bars it misses. A pure function of its inputs, so it runs as
one Dask task like a trial."""
from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from stages.lib.hands.morphology import Hand
from stages.lib.physics.trial import Setup, object_model
from stages.lib.whole_hand_model.plan import refit


def refit_setup(setup: Setup, goals: Mapping[str, np.ndarray], fparams: Mapping[str, Any],
                whparams: Mapping[str, Any], hand: Mapping[str, Any], iterations: int
                ) -> tuple[Setup | None, str]:
    """``setup`` (the designed hand's) with ``hand`` (a Hand's dict) and the plan re-fitted
    to it in at most ``iterations``; (None, the bars missed) when the re-fitted plan is not
    valid."""
    out = refit(setup.task, object_model(setup.obj), goals, fparams, whparams,
                Hand.from_dict(hand), setup.base_pos, setup.base_quat, setup.plan,
                int(iterations))
    if not out.ok:
        return None, out.why
    return Setup(setup.task, setup.obj, setup.params, out.arrays(goals), dict(hand),
                 setup.base_pos, setup.base_quat, setup.contact_mu), ""
