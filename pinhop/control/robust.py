"""The controller settings that cope with what the model does not know (issue 13).

:func:`robust_settings` is :class:`~pinhop.control.hopping.ControllerSettings` with the
additions of issue 13 switched on; each is a setting of its own and tested on its own:

* ``estimate_body_mass``: the body's mass estimated from each flight flown
  (:mod:`pinhop.control.estimation`), the controller planning with it from the next
  touch-down on. This removes the steady step error of a wrong body mass at its source
  (the planner's model) instead of trimming it with the foothold loop: at +20 % body mass
  the foothold loop alone needs a 45 mm correction, beyond its 20 mm cap, and the steps
  stay 31 mm off; lifting the cap makes it converge (mean 1.1 mm over 60 hops) but a
  correction that large also feeds any push or landing error back into the next hops.
  So the cap stays (``step_correction_limit``, 20 mm: it is meant for the millimetre biases
  of the compliant ground), and the model is what gets corrected.
* ``foothold_reject``: a step error beyond 10 mm is a disturbance (a push, an unknown step
  of the ground), not a bias, and is not integrated by the foothold loop, so the step after
  the disturbance is not thrown off by a correction learnt from it.

The default ``ControllerSettings()`` keeps all of them off: the paper's runs stay as they
were (``tests/experiments/test_paper.py``).
"""

from __future__ import annotations

import dataclasses

from pinhop.control.hopping import ControllerSettings

#: Step errors beyond this are disturbances for the foothold loop [m].
DISTURBANCE_STEP_ERROR = 0.01


def robust_settings(base: ControllerSettings | None = None) -> ControllerSettings:
    """``base`` (default settings if None) with issue 13's additions switched on."""
    base = base if base is not None else ControllerSettings()
    return dataclasses.replace(base, estimate_body_mass=True,
                               foothold_reject=DISTURBANCE_STEP_ERROR)
