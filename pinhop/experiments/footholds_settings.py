"""The settings, result and error of the foothold scheduler (:mod:`.footholds`)."""

from __future__ import annotations

from dataclasses import dataclass, field

from pinhop.errors import InfeasibleHopError
from pinhop.feasibility.evaluation import Evaluation
from pinhop.model.coordinates import Shape
from pinhop.planning.flight import PAPER_TAKEOFF, PAPER_TOUCHDOWN
from pinhop.planning.sequence import HopSpec

#: The speeds a hop may take [m/s] (0.1 m/s apart).
DEFAULT_VELOCITIES = tuple(round(0.5 + 0.1 * k, 2) for k in range(11))


class CourseInfeasibleError(InfeasibleHopError):
    """No sequence of feasible hops crosses the course.

    Attributes:
        hop_index: The hop that cannot be made (0: the first flight).
        constraint: The constraint that forbids it ("step_length", "step_height",
            "foothold", "obstacle", or a feasibility constraint name).
    """

    def __init__(self, message: str, hop_index: int, constraint: str) -> None:
        super().__init__(message)
        self.hop_index = hop_index
        self.constraint = constraint


@dataclass(frozen=True)
class ScheduleSettings:
    """How :func:`schedule_hops` chooses.

    Attributes:
        step_length: Nominal step length lambda [m].
        step_range: Admissible step lengths (min, max) [m].
        max_step_height: Largest |delta| [m].
        max_velocity_change: Largest |nu_k - nu_{k-1}| [m/s].
        velocities: Speeds a hop may take [m/s].
        edge_margin: Smallest distance of toe and heel to the ends of their surface [m].
        margin_cap: Margins beyond this count as this [m] (long flat parts are all good).
        grid: Spacing of the candidate footholds on a surface [m].
        band_margin: Smallest normalised feasibility margin a speed needs in steady state.
        robustness: Each chosen hop must also be feasible with its step length this much
            shorter and longer [m] (it is re-aimed from where the foot really landed).
        slope_approach: Extra downward foot speed landing on an upward slope [m/s]
            (:func:`landing_motion`).
        takeoff: Take-off shape of every hop.
        touchdown: Touch-down shape of every hop.
    """

    step_length: float = 0.4
    step_range: tuple[float, float] = (0.28, 0.55)
    max_step_height: float = 0.06
    max_velocity_change: float = 0.3
    velocities: tuple[float, ...] = DEFAULT_VELOCITIES
    edge_margin: float = 0.01
    margin_cap: float = 0.03
    grid: float = 0.01
    band_margin: float = 0.01
    slope_approach: float = 0.05
    robustness: float = 0.005
    takeoff: Shape = PAPER_TAKEOFF
    touchdown: Shape = PAPER_TOUCHDOWN


@dataclass(frozen=True)
class HopSchedule:
    """The chosen hops.

    Attributes:
        footholds: Foothold 0 (the take-off) to K (the last landing), (x, y) [m].
        hops: The K hops (objectives and shapes); hop k flies from foothold k to k + 1.
        margins: Distance of the foot's ends to its surface's edges at each foothold [m].
        evaluations: The exact feasibility evaluation of each hop (with its previous hop).
        notes: What was adapted, in words.
    """

    footholds: tuple[tuple[float, float], ...]
    hops: tuple[HopSpec, ...]
    margins: tuple[float, ...]
    evaluations: tuple[Evaluation, ...] = field(repr=False)
    notes: tuple[str, ...] = ()
