"""The paper's two experiments (section 4), run closed loop on the compliant ground.

* :func:`steady_state_config` -- section 4.1: nu = 1 m/s, lambda = 0.4 m, delta = 0, the paper's
  take-off and touch-down shapes, hop after hop;
* :func:`transition_config` -- section 4.2: a first hop as in 4.1, the next with step length and
  velocity +20 % in one hop, then steady at the new values.

:func:`run_experiment` executes an :class:`ExperimentConfig` with the
:class:`~pinhop.control.hopping.HoppingController` in pinhop's
:class:`~pinhop.sim.simulator.Simulator` and measures every hop (:class:`HopMetrics`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from functools import cached_property

import numpy as np

from pinhop.control.hopping import ControllerSettings, HoppingController, HopRecord
from pinhop.deprecation import deprecated_alias
from pinhop.errors import ConfigurationError
from pinhop.model.analytic import cog_velocity
from pinhop.model.robot import Robot, load_robot
from pinhop.planning.flight import PAPER_OBJECTIVE, PAPER_TAKEOFF, PAPER_TOUCHDOWN, HopObjective
from pinhop.planning.limits import DEFAULT_FRICTION
from pinhop.planning.sequence import HopSpec
from pinhop.sim.ground import GroundParameters
from pinhop.sim.log import TAKEOFF, TOUCHDOWN, SimulationLog
from pinhop.sim.simulator import (
    DEFAULT_DT_FLIGHT,
    DEFAULT_DT_STANCE,
    SimulationResult,
    Simulator,
    event_driven,
)
from pinhop.sim.terrain import FlatTerrain, Terrain

#: Duration after a touch-down excluded from the friction margin [s]: the foot lands with
#: Xdot_F = -1 m/s (the paper's kick) and slides until the compliant ground's friction stops it.
IMPACT_WINDOW = 0.01

#: Fraction of the weight below which stance rows are left out of the ZMP and friction
#: margins [-]: as the foot unloads at lift-off, R_y and the ankle torque vanish together
#: and their ratio is dominated by sub-millimetre tracking errors (the truncation keeps the
#: ZMP in the foot there regardless).
LOADED_FRACTION = 0.2

#: Section 4.1's hop: objectives, shapes, default foot motion and clearance.
PAPER_HOP = HopSpec(objective=PAPER_OBJECTIVE, takeoff=PAPER_TAKEOFF, touchdown=PAPER_TOUCHDOWN)


@dataclass(frozen=True)
class ExperimentConfig:
    """Everything that defines a closed-loop run.

    Attributes:
        name: Short name ("steady", "transition", ...).
        hops: The flights to execute, in order; the run ends at the last one's touch-down.
        controller: Controller settings (gains, feed-forward, truncation).
        ground: Parameters of the simulated ("real") ground.
        terrain: Terrain height profile.
        dt_flight: Integrator step in flight [s].
        dt_stance: Integrator step in stance [s].
        friction: Friction coefficient used for the per-hop friction margins [-]; the
            simulated ground's own coefficient is ``ground.friction``.
    """

    name: str
    hops: tuple[HopSpec, ...]
    controller: ControllerSettings = field(default_factory=ControllerSettings)
    ground: GroundParameters = field(default_factory=GroundParameters)
    terrain: Terrain = field(default_factory=FlatTerrain)
    dt_flight: float = DEFAULT_DT_FLIGHT
    dt_stance: float = DEFAULT_DT_STANCE
    friction: float = DEFAULT_FRICTION

    def __post_init__(self) -> None:
        """Reject an empty hop list, foreign hop objects and bad numbers."""
        if not self.hops:
            raise ConfigurationError(f"experiment '{self.name}' needs at least one hop")
        for k, hop in enumerate(self.hops):
            if not isinstance(hop, HopSpec):
                raise ConfigurationError(
                    f"experiment '{self.name}': hops[{k}] must be a HopSpec, "
                    f"got {type(hop).__name__}"
                )
        for name in ("dt_flight", "dt_stance", "friction"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ConfigurationError(
                    f"experiment '{self.name}': {name} must be a positive number, got {value!r}"
                )

    def settings_dict(self) -> dict:
        """The settings as plain JSON-ready values (SI units, radians)."""
        return {
            "name": self.name,
            "hop_count": len(self.hops),
            "hops": [
                {
                    "velocity": h.objective.velocity,
                    "step_length": h.objective.step_length,
                    "step_height": h.objective.step_height,
                    "takeoff": [h.takeoff.theta12, h.takeoff.theta23, h.takeoff.theta3],
                    "touchdown": [h.touchdown.theta12, h.touchdown.theta23, h.touchdown.theta3],
                }
                for h in self.hops
            ],
            "controller": asdict(self.controller),
            "ground": asdict(self.ground),
            "terrain": repr(self.terrain),
            "friction_for_margins": self.friction,
            "dt_flight": self.dt_flight,
            "dt_stance": self.dt_stance,
        }


def steady_state_config(hops: int = 20, **kwargs: object) -> ExperimentConfig:
    """The configuration of section 4.1: ``hops`` identical hops at 1 m/s, 0.4 m, 0 m."""
    if not isinstance(hops, int) or hops < 1:
        raise ConfigurationError(f"hops must be an integer >= 1, got {hops!r}")
    return ExperimentConfig(name="steady", hops=(PAPER_HOP,) * hops, **kwargs)  # type: ignore[arg-type]


def transition_config(hops: int = 20, factor: float = 1.2, **kwargs: object) -> ExperimentConfig:
    """The configuration of section 4.2: one hop as 4.1, then step and velocity x ``factor``."""
    if not isinstance(hops, int) or hops < 2:
        raise ConfigurationError(f"the transition needs an integer >= 2 hops, got {hops!r}")
    if not (math.isfinite(factor) and factor > 0.0):
        raise ConfigurationError(f"factor must be positive, got {factor}")
    o = PAPER_OBJECTIVE
    changed = HopSpec(
        objective=HopObjective(factor * o.velocity, factor * o.step_length, o.step_height),
        takeoff=PAPER_TAKEOFF,
        touchdown=PAPER_TOUCHDOWN,
    )
    return ExperimentConfig(
        name="transition", hops=(PAPER_HOP,) + (changed,) * (hops - 1), **kwargs  # type: ignore[arg-type]
    )


#: Deprecated names (they read as computations but return a configuration), kept one release.
steady_state = deprecated_alias(steady_state_config, "steady_state")
transition = deprecated_alias(transition_config, "transition")


@dataclass(frozen=True)
class HopMetrics:
    """What one hop achieved (flight k and the stance that follows it). SI units, radians.

    Attributes:
        index: Hop number k.
        takeoff_time: Time the foot left the ground [s].
        touchdown_time: Time it landed [s] (a run ending in flight has no metrics for it).
        step_length: Horizontal distance from the previous foothold [m].
        step_height: Vertical distance from the previous foothold [m].
        step_length_planned: The objective lambda [m].
        flight_velocity: Mean forward COG velocity over the flight [m/s].
        flight_velocity_planned: The objective nu [m/s].
        foot_apex: Highest foot height above the take-off foothold in flight [m].
        foot_apex_planned: The plan's own apex above the take-off foothold [m].
        theta3_touchdown: Body angle at touch-down [rad].
        theta3_touchdown_planned: Desired body angle at touch-down [rad].
        mu_G: Mean angular momentum about the COG over the flight [kg m^2/s].
        mu_G_planned: The plan's mu_G [kg m^2/s].
        flight_time: Measured flight duration [s].
        flight_time_planned: T_fl [s].
        zmp_min: Smallest ZMP ahead of the ankle in the following stance, while R_y >
            ``LOADED_FRACTION`` of the weight [m].
        zmp_max: Largest ZMP [m].
        zmp_margin: Smallest distance of the ZMP to a foot edge [m] (negative: tipping).
        friction_ratio: Largest |R_x| / R_y over the stance, after the impact transient
            (the first ``IMPACT_WINDOW`` seconds, while the foot arriving at -1 m/s slides
            to rest on the compliant ground) and while R_y > ``LOADED_FRACTION`` of the weight [-].
        friction_margin: friction - friction_ratio [-] (negative: slipping).
    """

    index: int
    takeoff_time: float
    touchdown_time: float
    step_length: float
    step_height: float
    step_length_planned: float
    flight_velocity: float
    flight_velocity_planned: float
    foot_apex: float
    foot_apex_planned: float
    theta3_touchdown: float
    theta3_touchdown_planned: float
    mu_G: float
    mu_G_planned: float
    flight_time: float
    flight_time_planned: float
    zmp_min: float
    zmp_max: float
    zmp_margin: float
    friction_ratio: float
    friction_margin: float


@dataclass(frozen=True)
class ExperimentResult:
    """A finished (or failed) run with its per-hop measurements.

    Attributes:
        config: What was run.
        robot: The robot simulated.
        simulation: The simulator's result (log, failure, timing).
        records: The controller's per-hop plans and touch-down measurements.
        hops: Measured metrics, one per completed flight.
    """

    config: ExperimentConfig
    robot: Robot
    simulation: SimulationResult
    records: tuple[HopRecord, ...]
    hops: tuple[HopMetrics, ...]

    @property
    def log(self) -> SimulationLog:
        """The simulation log."""
        return self.simulation.log

    @cached_property
    def log_arrays(self) -> dict[str, np.ndarray]:
        """The log's arrays plus ``theta3`` and the planned overlays, computed once.

        The overlays are those of :func:`planned_arrays`, of the log's length.
        """
        arrays = self.log.to_arrays()
        arrays["theta3"] = body_angles(self.log.q)
        arrays.update(planned_arrays(self.log, self.records))
        return arrays

    @property
    def ok(self) -> bool:
        """True when the run completed every hop without failure."""
        return self.simulation.failure is None and len(self.hops) == len(self.config.hops)

    def summary(self) -> dict:
        """JSON-ready summary: settings, per-hop metrics, failure, speed."""
        failure = self.simulation.failure
        return {
            "settings": self.config.settings_dict(),
            "completed": self.ok,
            "failure": None
            if failure is None
            else {"time": failure.time, "kind": failure.kind, "reason": failure.reason},
            "backend": self.simulation.log.meta.get("backend"),
            "simulated_time": self.simulation.simulated_time,
            "wall_time": self.simulation.wall_time,
            "realtime_factor": self.simulation.realtime_factor,
            "hops": [{k: _json_number(v) for k, v in asdict(h).items()} for h in self.hops],
        }

    def table(self) -> str:
        """Per-hop metrics as a text table (mm, degrees and % at this user-facing edge)."""
        lines = [
            f"{'hop':>3} {'step [mm]':>10} {'v [m/s]':>8} {'apex [mm]':>10} {'plan [mm]':>10} "
            f"{'th3_td [deg]':>12} {'mu_G':>8} {'mu_plan':>8} {'ZMP mrg [mm]':>12} "
            f"{'fric mrg':>8}"
        ]
        for h in self.hops:
            lines.append(
                f"{h.index:3d} {1e3 * h.step_length:10.2f} {h.flight_velocity:8.4f} "
                f"{1e3 * h.foot_apex:10.2f} {1e3 * h.foot_apex_planned:10.2f} "
                f"{math.degrees(h.theta3_touchdown):12.3f} {h.mu_G:8.4f} {h.mu_G_planned:8.4f} "
                f"{1e3 * h.zmp_margin:12.2f} {h.friction_margin:8.3f}"
            )
        failure = self.simulation.failure
        if failure is not None:
            lines.append(f"FAILED: {failure}")
        return "\n".join(lines)


def _json_number(value: object) -> object:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def body_angles(q: np.ndarray) -> np.ndarray:
    """Body angle theta3 = theta1 + theta12 + theta23 [rad] for each row of an (N, 6) ``q``."""
    return np.arctan2(q[:, 3], q[:, 2]) + q[:, 4] + q[:, 5]


def measure_hops(
    robot: Robot, log: SimulationLog, records: tuple[HopRecord, ...], friction: float
) -> tuple[HopMetrics, ...]:
    """Per-hop metrics from the simulation log and the controller's records."""
    events = log.events
    takeoffs = [e for e in events if e.kind == TAKEOFF]
    touchdowns = [e for e in events if e.kind == TOUCHDOWN]
    weight = robot.params.total_mass * robot.params.gravity
    l_f1, l_f2 = robot.params.toe_length, robot.params.heel_length
    theta3 = body_angles(log.q)
    out = []
    previous_foot = log.foot[0].copy()
    takeoff_times = np.array([e.time for e in takeoffs])
    touchdown_times = np.array([e.time for e in touchdowns])
    for k, record in enumerate(records):
        if record.touchdown_time is None:
            break
        # the controller switches on the first observation at or after the contact event
        # (it ignores contacts early in a flight), so its event is the last one before
        candidates = np.nonzero(touchdown_times <= record.touchdown_time + 1e-9)[0]
        if candidates.size == 0:
            break
        touch = touchdowns[int(candidates[-1])]
        t_down = touch.time
        # the flight starts at the last take-off before this touch-down (or the log's start)
        earlier = takeoff_times[takeoff_times < t_down]
        t_up = float(earlier[-1]) if earlier.size else float(log.t[0])
        flight = (log.t >= t_up) & (log.t <= t_down) & (log.phase == 0)
        if not flight.any():
            break
        plan = record.flight
        foot = np.asarray(touch.foot, dtype=float)
        td_row = min(int(np.searchsorted(log.t, t_down)), len(log.t) - 1)
        # stance after this flight: up to the next take-off (or the end of the log)
        later = takeoff_times[takeoff_times > t_down]
        t_next = float(later[0]) if later.size else float(log.t[-1])
        stance = (log.t >= t_down) & (log.t <= t_next) & (log.phase == 1)
        loaded = stance & (log.grf[:, 1] > LOADED_FRACTION * weight)
        zmp_rows = loaded & log.zmp_valid
        settled = loaded & (log.t >= t_down + IMPACT_WINDOW)
        if record.stance is None:  # the run ends here: no planned stance to measure
            zmp_rows = settled = np.zeros_like(stance)
        if zmp_rows.any():
            zmp_min = float(np.min(log.zmp[zmp_rows]))
            zmp_max = float(np.max(log.zmp[zmp_rows]))
            zmp_margin = min(zmp_min + l_f2, l_f1 - zmp_max)
        else:
            zmp_min = zmp_max = zmp_margin = math.nan
        if settled.any():
            ratio = float(np.max(np.abs(log.grf[settled, 0]) / log.grf[settled, 1]))
        else:
            ratio = math.nan
        out.append(
            HopMetrics(
                index=k,
                takeoff_time=t_up,
                touchdown_time=t_down,
                step_length=float(foot[0] - previous_foot[0]),
                step_height=float(foot[1] - previous_foot[1]),
                step_length_planned=record.objective.step_length,
                flight_velocity=float(np.mean(log.vcom[flight, 0])),
                flight_velocity_planned=record.objective.velocity,
                foot_apex=float(np.max(log.foot[flight, 1]) - previous_foot[1]),
                foot_apex_planned=float(plan.foot_apex - plan.takeoff_foot[1]),
                theta3_touchdown=float(theta3[td_row]),
                theta3_touchdown_planned=plan.touchdown_shape.theta3,
                mu_G=float(np.mean(log.mu_G[flight])),
                mu_G_planned=plan.mu_G,
                flight_time=t_down - t_up,
                flight_time_planned=plan.T_fl,
                zmp_min=zmp_min,
                zmp_max=zmp_max,
                zmp_margin=zmp_margin,
                friction_ratio=ratio,
                friction_margin=friction - ratio,
            )
        )
        previous_foot = foot
    return tuple(out)


def planned_arrays(log: SimulationLog, records: tuple[HopRecord, ...]) -> dict[str, np.ndarray]:
    """The plan evaluated on the log's time grid, for overlays (NaN where no plan applies).

    Keys: ``planned_vcom_x`` (N,), ``planned_foot`` (N, 2), ``planned_mu_G`` (N,),
    ``planned_theta3`` (N,).
    """
    n = len(log.t)
    vx = np.full(n, np.nan)
    foot = np.full((n, 2), np.nan)
    mu = np.full(n, np.nan)
    th3 = np.full(n, np.nan)
    for record in records:
        plan = record.flight
        end = record.touchdown_time if record.touchdown_time is not None else log.t[-1]
        rows = (log.t >= record.takeoff_time) & (log.t <= min(end, record.takeoff_time + plan.T_fl))
        if rows.any():
            tau = np.clip(log.t[rows] - record.takeoff_time, 0.0, plan.T_fl)
            xf, yf = plan.foot(tau)
            foot[rows] = np.stack([xf, yf], axis=1)
            vx[rows] = plan.cog(tau, 1)[0]
            mu[rows] = plan.mu_G
            th3[rows] = plan.theta3(tau)
        if record.stance is not None and record.touchdown_time is not None:
            st = record.stance
            rows = (log.t >= record.touchdown_time) & (log.t <= record.touchdown_time + st.duration)
            if rows.any():
                tau = log.t[rows] - record.touchdown_time
                foot[rows] = st.foothold
                th3[rows] = st.theta3(tau)
                t12, t23, t1 = st.angles(tau, 0)
                d12, d23, d1 = st.angles(tau, 1)
                vx[rows] = cog_velocity(  # time derivative of eqs. (1)-(2), foot at rest
                    st.params, t12, t23, t1 + t12 + t23, 0.0, 0.0, d12, d23, d1 + d12 + d23
                )[0]
    return {"planned_vcom_x": vx, "planned_foot": foot, "planned_mu_G": mu, "planned_theta3": th3}


def run_experiment(
    config: ExperimentConfig,
    robot: Robot | None = None,
    progress: bool | None = None,
    backend: str = "auto",
) -> ExperimentResult:
    """Run ``config`` closed loop and measure every hop.

    The robot starts at the first planned take-off (as the paper sets its first hop
    manually); the run ends shortly after the last flight's touch-down, or at a failure
    (the log is kept up to it and ``result.simulation.failure`` says when and why).

    Args:
        config: The experiment.
        robot: The robot; default :func:`load_robot`.
        progress: Show a progress bar (None: automatic).
        backend: Simulation backend, ``"auto"``, ``"native"`` or ``"python"``
            (:class:`~pinhop.sim.simulator.Simulator`).

    Returns:
        The result with its per-hop metrics.
    """
    robot = robot if robot is not None else load_robot()
    controller = HoppingController(robot, list(config.hops), config.controller)
    q0, v0 = controller.initial_state()
    sim = Simulator(
        robot,
        ground=config.ground,
        terrain=config.terrain,
        dt_flight=config.dt_flight,
        dt_stance=config.dt_stance,
        progress=progress,
        backend=backend,
    )
    estimate = sum(h.objective.step_length / h.objective.velocity for h in config.hops)
    duration = 3.0 * estimate + 1.0
    settle = 0.02  # s of stance logged after the last touch-down, for its footfall

    @event_driven
    def stop(observation: object, events: object) -> float | bool:
        # once the last flight has landed: end the run ``settle`` after its touch-down
        record = controller.records[-1] if controller.records else None
        if controller.done and record is not None and record.touchdown_time is not None:
            return record.touchdown_time + settle
        return False

    result = sim.run(controller, q0, v0, duration, stop=stop)
    records = tuple(controller.records)
    hops = measure_hops(robot, result.log, records, config.friction)
    return ExperimentResult(
        config=config, robot=robot, simulation=result, records=records, hops=hops
    )
