"""An observation model between the simulated robot and the controller.

:func:`with_sensors` wraps any controller so that it sees the robot through sensors: the
:class:`SensorModel`'s Gaussian noise (a seeded generator, so a run is reproducible), a
constant bias, a sample rate and a delay. It sits at the controller boundary, in Python:
the wrapper receives the simulator's exact :class:`~pinhop.control.interface.Observation`
and hands the controller a measured one.

* Samples are taken every ``sample_period`` from the run's start (or at every call of the
  controller when ``sample_period`` is None), each with fresh noise.
* A sample reaches the controller ``delay`` after it was taken: the controller sees the
  newest delivered sample, with the current time (its own clock is exact; its data are
  old). A touch-down is therefore seen up to ``sample_period + delay`` late.
* A :class:`~pinhop.control.interface.ScheduledController` is called back at every sample
  delivery (its schedules are cut there), so its touch-down and its state checks see each
  sample as a real controller polling its sensors would.

What stays exact: the joint servos of a command (the PD law a backend evaluates as the
drives would, on their own encoders) and the clock. The noise perturbs what the controller
plans from: the touch-down state, the foothold, and whatever it checks in flight.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from pinhop.control.interface import (
    CommandSchedule,
    ContactInfo,
    Controller,
    JointCommand,
    Observation,
)
from pinhop.errors import ConfigurationError

#: Tolerance on sample instants [s] (the backends' event tolerance is 1e-12 s).
_TIME_TOLERANCE = 1e-9


def _triple(name: str, value: object, count: int) -> tuple[float, ...]:
    try:
        values = tuple(float(x) for x in value)  # type: ignore[attr-defined]
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(f"SensorModel.{name} must be {count} numbers, got {value!r}") \
            from exc
    if len(values) != count or not all(math.isfinite(x) for x in values):
        raise ConfigurationError(
            f"SensorModel.{name} must be {count} finite numbers, got {value!r}"
        )
    return values


@dataclass(frozen=True)
class SensorModel:
    """Noise, bias, sample rate and delay of what the controller measures.

    Attributes:
        angle_noise: Standard deviation of each joint angle (theta1, theta12, theta23) [rad].
        rate_noise: Standard deviation of each joint rate [rad/s].
        foot_noise: Standard deviation of each coordinate of the foot position [m].
        foot_velocity_noise: Standard deviation of the ankle velocity ``v[0:2]`` [m/s].
        force_noise: Standard deviation of each ground force component [N].
        angle_bias: Constant error of (theta1, theta12, theta23) [rad].
        rate_bias: Constant error of the joint rates [rad/s].
        foot_bias: Constant error of the foot position (x, y) [m].
        delay: Time from a sample to the controller [s], in [0, 0.1].
        sample_period: Time between samples [s], in (0, 0.05]; None: a sample at every
            call of the controller.
        seed: Seed of the noise generator.
    """

    angle_noise: float = 0.0
    rate_noise: float = 0.0
    foot_noise: float = 0.0
    foot_velocity_noise: float = 0.0
    force_noise: float = 0.0
    angle_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rate_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    foot_bias: tuple[float, float] = (0.0, 0.0)
    delay: float = 0.0
    sample_period: float | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        """Validate: finite, non-negative deviations; a delay needs a sample period."""
        for name in ("angle_noise", "rate_noise", "foot_noise", "foot_velocity_noise",
                     "force_noise"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0.0):
                raise ConfigurationError(f"SensorModel.{name} must be a finite number >= 0, "
                                         f"got {value!r}")
        object.__setattr__(self, "angle_bias", _triple("angle_bias", self.angle_bias, 3))
        object.__setattr__(self, "rate_bias", _triple("rate_bias", self.rate_bias, 3))
        object.__setattr__(self, "foot_bias", _triple("foot_bias", self.foot_bias, 2))
        if not (isinstance(self.delay, int | float) and math.isfinite(self.delay)
                and 0.0 <= self.delay <= 0.1):
            raise ConfigurationError(f"SensorModel.delay must be in [0, 0.1] s, got "
                                     f"{self.delay!r}")
        period = self.sample_period
        if period is not None and not (
            isinstance(period, int | float) and math.isfinite(period) and 0.0 < period <= 0.05
        ):
            raise ConfigurationError(
                f"SensorModel.sample_period must be None or in (0, 0.05] s, got {period!r}"
            )
        if self.delay > 0.0 and period is None:
            raise ConfigurationError("SensorModel.delay needs a sample_period (the samples "
                                     "a delayed controller is handed)")
        if not (isinstance(self.seed, int) and not isinstance(self.seed, bool)):
            raise ConfigurationError(f"SensorModel.seed must be an integer, got {self.seed!r}")

    @property
    def exact(self) -> bool:
        """True when the controller would see the exact state."""
        return self == SensorModel(seed=self.seed)


class _Sensors:
    """The sampling, noise and delay line of one run."""

    def __init__(self, model: SensorModel) -> None:
        self.model = model
        self.rng = np.random.default_rng(model.seed)
        self.queue: deque[Observation] = deque()  # samples not yet delivered, oldest first
        self.delivered: Observation | None = None
        self.next_sample = -math.inf

    def reset(self, time: float) -> None:
        self.rng = np.random.default_rng(self.model.seed)
        self.queue.clear()
        self.delivered = None
        self.next_sample = time

    def measure(self, obs: Observation) -> Observation:
        """One noisy, biased sample of ``obs`` (same time stamp)."""
        m, rng = self.model, self.rng
        q = np.array(obs.q, dtype=float)
        v = np.array(obs.v, dtype=float)
        angle_error = np.asarray(m.angle_bias) + m.angle_noise * rng.standard_normal(3)
        rate_error = np.asarray(m.rate_bias) + m.rate_noise * rng.standard_normal(3)
        foot_error = np.asarray(m.foot_bias) + m.foot_noise * rng.standard_normal(2)
        velocity_error = m.foot_velocity_noise * rng.standard_normal(2)
        force_error = m.force_noise * rng.standard_normal(2)
        theta1 = math.atan2(q[3], q[2]) + angle_error[0]
        q[0] += foot_error[0]
        q[1] += foot_error[1]
        q[2], q[3] = math.cos(theta1), math.sin(theta1)
        q[4] += angle_error[1]
        q[5] += angle_error[2]
        v[0:2] += velocity_error
        v[2:5] += rate_error
        q.flags.writeable = False
        v.flags.writeable = False
        contact = obs.contact
        force = np.asarray(contact.force, dtype=float)
        if contact.in_contact:
            force = force + force_error
        measured = ContactInfo(contact.in_contact, q[:2].copy(), force, contact.zmp)
        return Observation(obs.time, q, v, measured)

    def observe(self, obs: Observation) -> Observation:
        """What the controller sees at ``obs.time`` (the true observation ``obs``)."""
        m, now = self.model, obs.time
        if m.sample_period is None:
            self.delivered = self.measure(obs)
        else:
            if now >= self.next_sample - _TIME_TOLERANCE:
                self.queue.append(self.measure(obs))
                periods = math.floor((now - self.next_sample) / m.sample_period + 1e-6) + 1
                self.next_sample += periods * m.sample_period
            while self.queue and self.queue[0].time + m.delay <= now + _TIME_TOLERANCE:
                self.delivered = self.queue.popleft()
            if self.delivered is None:  # nothing delivered yet: the first sample, late
                self.delivered = self.queue[0] if self.queue else self.measure(obs)
        seen = self.delivered
        return Observation(now, seen.q, seen.v, seen.contact)

    def next_call(self) -> float:
        """The next instant the controller must be called (a sample or a delivery) [s]."""
        if self.model.sample_period is None:
            return math.inf
        best = self.next_sample
        if self.queue:
            best = min(best, self.queue[0].time + self.model.delay)
        return best


class SensedController:
    """A controller that sees the robot through a :class:`SensorModel`.

    Args:
        controller: The controller (it keeps every attribute; :attr:`inner` is it).
        sensors: The observation model.
    """

    def __init__(self, controller: Controller, sensors: SensorModel) -> None:
        if not isinstance(sensors, SensorModel):
            raise ConfigurationError(f"sensors must be a SensorModel, got {type(sensors).__name__}")
        self.inner = controller
        self.sensors = sensors
        self._line = _Sensors(sensors)

    def __getattr__(self, name: str) -> object:
        """The wrapped controller's attributes (records, done, ...), never its schedule()."""
        if name in ("schedule", "inner", "_line", "sensors"):
            raise AttributeError(name)
        return getattr(self.inner, name)

    def reset(self, observation: Observation) -> None:
        """Reset the sensors and the controller (which sees the first sample)."""
        self._line.reset(observation.time)
        self.inner.reset(self._line.observe(observation))

    def command(self, observation: Observation) -> JointCommand:
        """The controller's command for the measured observation."""
        return self.inner.command(self._line.observe(observation))


class SensedScheduledController(SensedController):
    """:class:`SensedController` of a scheduled controller: schedules cut at each sample."""

    def schedule(self, observation: Observation) -> CommandSchedule:
        """The controller's schedule for the measured observation, cut at the next sample."""
        inner = self.inner.schedule(self._line.observe(observation))  # type: ignore[attr-defined]
        cut = self._line.next_call()
        if cut >= inner.expires_at:
            return inner
        return CommandSchedule(inner.start, inner.table, inner.kp, inner.kd, inner.zmp_window,
                               inner.sinkage, expires_at=cut)


def with_sensors(controller: Controller, sensors: SensorModel | None) -> Controller:
    """``controller`` seeing the robot through ``sensors`` (itself when None or exact)."""
    if sensors is None:
        return controller
    if callable(getattr(controller, "schedule", None)):
        return SensedScheduledController(controller, sensors)
    return SensedController(controller, sensors)
