"""Section 4.1's objectives and shapes, the paper's reference hop."""

from __future__ import annotations

from pinhop.model.coordinates import Shape
from pinhop.planning.flight.inputs import HopObjective

#: Section 4.1's objectives and shapes.
PAPER_OBJECTIVE = HopObjective(velocity=1.0, step_length=0.4, step_height=0.0)
PAPER_TAKEOFF = Shape.from_degrees(42.0, -9.5, 90.0)
PAPER_TOUCHDOWN = Shape.from_degrees(44.0, -42.5, 80.0)
