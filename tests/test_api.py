"""The flat public surface: the main names from ``pinhop``, lazily, with one-way imports."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest

import pinhop

MAIN_NAMES = (
    "load_robot", "HopObjective", "plan_flight", "HopSpec", "ExperimentConfig",
    "run_experiment", "Simulator", "Shape", "PAPER_TAKEOFF", "PAPER_TOUCHDOWN",
    "steady_state_config", "transition_config", "HoppingController",
)


@pytest.mark.parametrize("name", MAIN_NAMES)
def test_main_names_come_from_their_modules(name: str) -> None:
    assert name in pinhop.__all__
    value = getattr(pinhop, name)
    module = sys.modules[value.__module__] if hasattr(value, "__module__") else None
    assert module is not None and module.__name__.startswith("pinhop."), (name, module)


def test_unknown_name_is_an_attribute_error() -> None:
    with pytest.raises(AttributeError, match="no_such_name"):
        _ = pinhop.no_such_name  # type: ignore[attr-defined]


_PROBE = textwrap.dedent(
    """
    import json, sys
    import pinhop
    after_import = sorted(m for m in sys.modules if m.startswith("pinhop."))
    import pinhop.planning.flight, pinhop.planning.sequence, pinhop.control.hopping
    _ = pinhop.plan_flight, pinhop.HopSpec, pinhop.HopObjective
    after_planning = sorted(m for m in sys.modules if m.startswith("pinhop."))
    print(json.dumps([after_import, after_planning]))
    """
)


def test_import_arrows_point_one_way() -> None:
    """``import pinhop`` and the planning/control layers never load the simulator."""
    out = subprocess.run(
        [sys.executable, "-c", _PROBE], capture_output=True, text=True, check=True, timeout=120
    )
    after_import, after_planning = json.loads(out.stdout.splitlines()[-1])
    for mods in (after_import, after_planning):
        loaded = [
            m for m in mods if m.startswith(("pinhop.sim", "pinhop.experiments", "pinhop.cli"))
        ]
        assert not loaded, f"imported too much: {loaded}"
    assert not any(m.startswith("pinhop.planning") for m in after_import), after_import


def test_deprecated_config_names_warn_and_forward() -> None:
    from pinhop.experiments import paper

    with pytest.warns(DeprecationWarning, match="steady_state_config"):
        old = paper.steady_state(3)
    assert old == pinhop.steady_state_config(3)
    with pytest.warns(DeprecationWarning, match="transition_config"):
        old = paper.transition(3)
    assert old == pinhop.transition_config(3)


def test_joint_angles_is_a_deprecated_alias_of_knee_hip_angles() -> None:
    import numpy as np

    plan = pinhop.plan_flight(
        pinhop.load_robot(), pinhop.PAPER_OBJECTIVE, pinhop.PAPER_TAKEOFF, pinhop.PAPER_TOUCHDOWN
    )
    t = np.linspace(0.0, plan.T_fl, 7)
    with pytest.warns(DeprecationWarning, match="knee_hip_angles"):
        old = plan.joint_angles(t, 1)
    new = plan.knee_hip_angles(t, 1)
    np.testing.assert_array_equal(old[0], new[0])
    np.testing.assert_array_equal(old[1], new[1])


def test_flight_plan_symbols_read_under_english_aliases() -> None:
    plan = pinhop.plan_flight(
        pinhop.load_robot(), pinhop.PAPER_OBJECTIVE, pinhop.PAPER_TAKEOFF, pinhop.PAPER_TOUCHDOWN
    )
    assert plan.flight_time == plan.T_fl
    assert plan.takeoff_vertical_cog_velocity == plan.Ydot_G_to
    assert plan.angular_momentum == plan.mu_G
    assert plan.touchdown_body_rate == plan.theta3dot_td
    assert plan.pullup_gains == (plan.K12, plan.K23)
    assert plan.clearance_time == plan.t_star
