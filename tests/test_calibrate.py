"""The fit of alpha, beta, gamma to section 4.1, and the URDF carrying its result."""

from __future__ import annotations

import json
import shutil

import pytest

from pinhop.calibrate import (
    CalibrationResult,
    PaperTargets,
    calibrate,
    paper_numbers,
    with_com_ratios,
    write_urdf_with_ratios,
)
from pinhop.cli import main
from pinhop.errors import ConfigurationError
from pinhop.model.robot import load_robot
from pinhop.paths import urdf_path


@pytest.fixture(scope="module")
def fit() -> CalibrationResult:
    return calibrate()


def test_fit_reproduces_the_four_numbers_exactly(fit):
    assert fit.success, fit.message
    # three independent equations (T_st repeats T_fl) for three unknowns: an exact fit, up to
    # the solver's tolerance; in units of the paper's last printed digit
    assert max(abs(r) for r in fit.scaled_residuals) < 1e-6, fit.table()
    for got, want, digit in zip(fit.predicted, PaperTargets().values, PaperTargets().precision,
                                strict=True):
        assert abs(got - want) < 0.5 * digit


def test_fit_agrees_with_the_errata(fit):
    # docs/ERRATA.md: alpha ~ 0.839, beta ~ 0.392, gamma ~ 0.020 (three decimals)
    assert fit.ratios == pytest.approx((0.839, 0.392, 0.020), abs=5e-4)


def test_fit_is_unique(fit):
    for start in ((0.3, 0.3, 0.3), (0.9, 0.8, 0.01)):
        other = calibrate(start=start)
        # the solver stops at xtol 1e-14 relative; 1e-8 allows for beta's weak conditioning
        assert other.ratios == pytest.approx(fit.ratios, abs=1e-8), start


def test_shipped_urdf_carries_the_fit(fit):
    params = load_robot().params
    # the URDF stores each ratio to 5 significant digits: 5e-6 rounding at most for alpha and
    # beta (0.8..., 0.3...), 5e-7 for gamma (0.01979...)
    assert params.alpha == pytest.approx(fit.alpha, abs=5.1e-6)
    assert params.beta == pytest.approx(fit.beta, abs=5.1e-6)
    assert params.gamma == pytest.approx(fit.gamma, abs=5.1e-7)


def test_stance_time_is_the_rest_of_the_step():
    t_fl, _, _, t_st = paper_numbers(load_robot().params)
    # eq. (28) in steady state: T_fl + T_st = lambda / nu = 0.4 s whatever alpha, beta, gamma
    assert t_fl + t_st == pytest.approx(0.4, abs=1e-14)
    t_fl, _, _, t_st = paper_numbers(with_com_ratios(load_robot().params, 0.6, 0.5, 0.1))
    assert t_fl + t_st == pytest.approx(0.4, abs=1e-14)


@pytest.mark.parametrize("ratios", [(0.0, 0.4, 0.02), (0.8, 1.0, 0.02), (0.8, 0.4, float("nan"))])
def test_ratios_must_lie_inside_the_links(ratios):
    with pytest.raises(ConfigurationError, match="must lie in"):
        with_com_ratios(load_robot().params, *ratios)


def test_write_urdf_round_trip(fit, tmp_path):
    source = tmp_path / "hopper.urdf"
    shutil.copy(urdf_path(), source)
    source.chmod(0o644)
    target = tmp_path / "fitted.urdf"
    shifted = CalibrationResult(
        0.7, 0.45, 0.03, fit.predicted, fit.targets, fit.scaled_residuals, True, 0, "test"
    )
    write_urdf_with_ratios(source, target, shifted)
    params = load_robot(target).params
    assert (params.alpha, params.beta, params.gamma) == pytest.approx((0.7, 0.45, 0.03), abs=1e-12)
    assert target.stat().st_mode & 0o777 == 0o644
    # masses, inertias and lengths untouched
    original = load_robot(source).params
    for a, b in zip(params.links, original.links, strict=True):
        assert (a.length, a.mass, a.inertia) == (b.length, b.mass, b.inertia)


def test_cli_prints_the_fit(capsys, fit):
    assert main(["calibrate", "--json"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    got = json.loads(out[-1])
    assert (got["alpha"], got["beta"], got["gamma"]) == pytest.approx(fit.ratios, abs=1e-8)
    assert main(["calibrate"]) == 0
    table = capsys.readouterr().out
    assert "theta3dot_td" in table and "alpha" in table
    assert main(["calibrate", "--start", "0,1,2"]) == 2
    assert capsys.readouterr().err.count("\n") == 1
