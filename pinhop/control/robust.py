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
* ``foothold_reject``: a landing more than 5 mm above or below the planned landing height
  is a surprise of the ground, not a bias: its step error is not integrated by the
  foothold loop, so the step after an unknown step of the ground is not thrown off by a
  correction learnt from it. (Rejecting every large step error instead also rejects the
  errors after a push, which ring over several hops and which the loop helps damp: the
  capture map lost 10 of 64 recovered pushes that way.)

The default ``ControllerSettings()`` keeps all of them off: the paper's runs stay as they
were (``tests/experiments/test_paper.py``).
"""

from __future__ import annotations

import dataclasses

from pinhop.control.hopping import ControllerSettings

#: A landing height this far off the plan is a surprise of the ground [m].
SURPRISE_HEIGHT = 0.005


def robust_settings(base: ControllerSettings | None = None) -> ControllerSettings:
    """``base`` (default settings if None) with issue 13's additions switched on."""
    base = base if base is not None else ControllerSettings()
    return dataclasses.replace(base, estimate_body_mass=True,
                               foothold_reject=SURPRISE_HEIGHT)


#: The foot's vertical speed at the planned touch-down of :func:`landing_settings` [m/s]
#: (0.1 - 0.4 all pass issue 13's surprise steps; 0.2 keeps the stance's first loads low).
LANDING_DESCENT = 0.2


#: How long past T_fl the references of :func:`landing_settings` go on [s]. The noise of
#: issue 13 makes contacts a few ms late, which the late references take (seeds 1-6 of the
#: noise row give the same steps with 10, 20 and 40 ms); on the softest ground
#: (k = 3e4 N/m) every flight lands 16 - 18 ms late (measured with the references held),
#: and 40 ms of references move the leg that far on, the foot lands 17 mm short, the
#: foothold loop saturates and T_st < 0 at hop 11. With 10 ms the leg is held after a
#: lateness that the noise does not produce (5 ms: noisy steps up to 17 mm off).
LANDING_LATE_WINDOW = 0.01


def landing_settings(base: ControllerSettings | None = None,
                     sensor_delay: float = 0.0) -> ControllerSettings:
    """:func:`robust_settings` with the touch-down of :mod:`pinhop.control.landing`.

    A descending touch-down whose references go on for ``LANDING_LATE_WINDOW`` past T_fl,
    the touch-down state fitted to the flight's samples (``sensor_delay`` [s]: the
    observations' known delay), and eq. (28) on the measured COG speed.
    """
    return dataclasses.replace(robust_settings(base), landing_descent=LANDING_DESCENT,
                               late_references=True, late_window=LANDING_LATE_WINDOW,
                               touchdown_filter=True, sensor_delay=sensor_delay,
                               measured_stance_time=True)


#: When :func:`combined_settings` compares a flight's take-off with its plan [s after the
#: take-off] (``RecoverySettings.takeoff_check``): 40 samples at 1 kHz average the noise of
#: issue 13's sensors; the flights last ~0.36 s.
TAKEOFF_CHECK = 0.04


def combined_settings(base: ControllerSettings | None = None,
                      sensor_delay: float = 0.0) -> ControllerSettings:
    """One profile for every row of issue 13: :func:`landing_settings` and push recovery.

    The landing's touch-down (descent, late references, filtered touch-down state, eq. (28)
    on the measured speed) with the flight watch and replanning (``replan_flight``) and the
    recovery hop after a push (``recovery_objectives``) of :mod:`pinhop.control.recovery`;
    the watch and the replanner work against the flight the landing flies. A flight that
    leaves its plan with its forward velocity on plan is a take-off error, replanned to its
    own foothold (``takeoff_errors``), and each flight's take-off is checked once, averaged
    over its first ``TAKEOFF_CHECK`` (a soft ground's take-off: MuJoCo's default contact
    sends the COG up 0.06 - 0.10 m/s faster than planned, every flight landed 17 - 18 ms
    late). The stance watch (``stance_watch``, :mod:`pinhop.control.stance_recovery`)
    replans a pushed stance.
    """
    landing = landing_settings(base, sensor_delay)
    recovery = dataclasses.replace(landing.recovery, takeoff_errors=True,
                                   takeoff_check=TAKEOFF_CHECK)
    return dataclasses.replace(landing, replan_flight=True, recovery_objectives=True,
                               recovery=recovery, stance_watch=True)
