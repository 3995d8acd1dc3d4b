"""Simulation backends: what runs a :class:`~pinhop.sim.simulator.Simulator` setup.

A backend (:class:`Backend`) says whether it can run a setup and, if not, why
(:meth:`Backend.supports` returns the reason or None), and runs it (:meth:`Backend.run`).
One module per backend: :mod:`pinhop.sim.backends.compiled` is pinhop's (the compiled
physics step of :mod:`pinhop.sim.native`, driven from Python at the discrete instants).
The slow pure-Python oracle of the tests (``tests/sim/oracle``) is another backend of the
same interface. Backends import :mod:`pinhop.sim.setup`, :mod:`pinhop.sim.log`,
:mod:`pinhop.sim.stop` and the native binding, never the simulator.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from pinhop.control.interface import Controller
from pinhop.sim.log import LogRecorder
from pinhop.sim.setup import SimulationResult, SimulationSettings
from pinhop.sim.stop import StopCondition


@runtime_checkable
class Backend(Protocol):
    """What runs a simulation."""

    #: Name recorded in the log's meta.
    name: str

    def supports(self, settings: SimulationSettings, controller: Controller) -> str | None:
        """Why this backend cannot run ``controller`` on ``settings``; None when it can."""
        ...

    def run(
        self,
        settings: SimulationSettings,
        controller: Controller,
        q0: np.ndarray,
        v0: np.ndarray,
        t0: float,
        t_end: float,
        stop: StopCondition | None,
        recorder: LogRecorder,
    ) -> SimulationResult:
        """Simulate from ``(q0, v0)`` at ``t0`` up to ``t_end``, ``stop`` or a failure."""
        ...
