"""Loading the hopper (pinhop.model.robot): Table I, one source of truth, clear errors."""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from pinhop.errors import ConfigurationError, ModelError
from pinhop.model.coordinates import check_configuration, paper_to_q
from pinhop.model.robot import Robot, load_robot

# Table I of the paper, as printed (I in kg m^2, docs/ERRATA.md item 5), and the foot of sec. 2.
TABLE_I = {
    "lower_leg": {"length": 0.342, "mass": 1.781, "inertia": 0.0138},
    "upper_leg": {"length": 0.308, "mass": 1.373, "inertia": 0.0218},
    "body": {"length": 0.666, "mass": 8.507, "inertia": 0.7979},
}
TOE_LENGTH, HEEL_LENGTH = 0.15, 0.05
# The URDF holds these decimals; parsing and one vector norm cost a few ulp, no more.
PARSE_RTOL = 1e-12


def test_parameters_equal_table_i(robot: Robot) -> None:
    """Lengths, masses and inertias are Table I's printed digits; l_F1 = 0.15, l_F2 = 0.05."""
    for link in robot.params.links:
        for field, printed in TABLE_I[link.name].items():
            np.testing.assert_allclose(
                getattr(link, field), printed, rtol=PARSE_RTOL, err_msg=f"{link.name}.{field}"
            )
    np.testing.assert_allclose(robot.params.toe_length, TOE_LENGTH, rtol=PARSE_RTOL, err_msg="l_F1")
    np.testing.assert_allclose(
        robot.params.heel_length, HEEL_LENGTH, rtol=PARSE_RTOL, err_msg="l_F2"
    )
    np.testing.assert_allclose(
        robot.params.total_mass, sum(row["mass"] for row in TABLE_I.values()), rtol=PARSE_RTOL
    )


def test_parameters_come_from_the_urdf(robot: Robot) -> None:
    """What Pinocchio reads equals the URDF's own numbers (parsed here with ElementTree)."""
    root = ET.parse(robot.urdf).getroot()
    joints = {j.get("name"): j for j in root.iter("joint")}
    lengths = {
        "lower_leg": joints["knee"],
        "upper_leg": joints["hip"],
        "body": joints["body_top_joint"],
    }
    for link in robot.params.links:
        element = next(el for el in root.iter("link") if el.get("name") == link.name)
        inertial = element.find("inertial")
        assert inertial is not None, f"{link.name} has no inertial"
        com_x = float(inertial.find("origin").get("xyz").split()[0])  # type: ignore[union-attr]
        length = float(lengths[link.name].find("origin").get("xyz").split()[0])  # type: ignore[union-attr]
        np.testing.assert_allclose(
            [link.mass, link.inertia, link.length, link.com_ratio * link.length],
            [
                float(inertial.find("mass").get("value")),  # type: ignore[union-attr, arg-type]
                float(inertial.find("inertia").get("izz")),  # type: ignore[union-attr, arg-type]
                length,
                com_x,
            ],
            rtol=PARSE_RTOL,
            err_msg=f"{link.name}: mass, izz, length, COM offset",
        )


def test_str_shows_the_table(robot: Robot) -> None:
    """str(robot) contains the parameter table with Table I's values."""
    text = str(robot)
    assert robot.params.table() in text, text
    for name, row in TABLE_I.items():
        line = next((ln for ln in text.splitlines() if ln.startswith(name)), None)
        assert line is not None, f"no row for {name} in:\n{text}"
        for value in row.values():
            assert f"{value:.4f}" in line, f"{value} missing from row '{line}'"
    assert f"l_F1 = {TOE_LENGTH:.3f} m" in text and f"l_F2 = {HEEL_LENGTH:.3f} m" in text, text


def test_gravity_along_minus_y() -> None:
    """Gravity is (0, -g, 0) with the g asked for."""
    robot = load_robot(gravity=9.5)
    np.testing.assert_array_equal(robot.model.gravity.linear, [0.0, -9.5, 0.0])
    assert robot.params.gravity == 9.5


@pytest.mark.parametrize("gravity", [0.0, -9.81, math.nan, math.inf])
def test_bad_gravity_raises(gravity: float) -> None:
    """Gravity must be positive and finite."""
    with pytest.raises(ModelError, match="gravity"):
        load_robot(gravity=gravity)


# ---------------------------------------------------------------- broken URDF files


def _write_variant(robot: Robot, tmp_path: Path, old: str, new: str, count: int = 1) -> Path:
    """A copy of the shipped URDF with ``old`` (a regex) replaced by ``new``."""
    text, replaced = re.subn(old, new, robot.urdf.read_text(), flags=re.S)
    assert replaced == count, f"pattern {old!r} matched {replaced} times, expected {count}"
    path = tmp_path / "variant.urdf"
    path.write_text(text)
    return path


def test_unmodified_copy_loads(robot: Robot, tmp_path: Path) -> None:
    """The variants below start from a copy that loads to the same parameters."""
    path = _write_variant(robot, tmp_path, r"<robot ", "<robot ")
    assert load_robot(path).params == robot.params


@pytest.mark.parametrize("frame", ["toe", "heel", "body_top"])
def test_missing_frame_is_named(robot: Robot, tmp_path: Path, frame: str) -> None:
    """Removing a required link (and its fixed joint) raises ModelError naming it."""
    path = _write_variant(
        robot, tmp_path, rf'<link name="{frame}"/>\s*<joint name="{frame}_joint".*?</joint>', ""
    )
    with pytest.raises(ModelError, match=f"'{frame}'"):
        load_robot(path)


def test_missing_joint_is_named(robot: Robot, tmp_path: Path) -> None:
    """A renamed hip joint raises ModelError naming 'hip'."""
    path = _write_variant(robot, tmp_path, r'<joint name="hip"', '<joint name="waist"')
    with pytest.raises(ModelError, match="'hip'"):
        load_robot(path)


@pytest.mark.parametrize("link", list(TABLE_I))
@pytest.mark.parametrize("mass", ["0", "-1.0"])
def test_non_positive_mass_is_named(robot: Robot, tmp_path: Path, link: str, mass: str) -> None:
    """A zero or negative mass raises ModelError naming the link."""
    printed = f"{TABLE_I[link]['mass']:.3f}"
    path = _write_variant(robot, tmp_path, rf'<mass value="{printed}"/>', f'<mass value="{mass}"/>')
    with pytest.raises(ModelError, match=rf"'{link}'.*mass"):
        load_robot(path)


@pytest.mark.parametrize("link", list(TABLE_I))
@pytest.mark.parametrize("izz", ["0", "-0.01"])
def test_non_positive_inertia_is_named(robot: Robot, tmp_path: Path, link: str, izz: str) -> None:
    """A zero or negative izz raises ModelError naming the link."""
    printed = f"{TABLE_I[link]['inertia']:.4f}".rstrip("0")
    path = _write_variant(robot, tmp_path, rf'izz="{printed}"', f'izz="{izz}"')
    with pytest.raises(ModelError, match=rf"'{link}'.*inertia"):
        load_robot(path)


def test_indefinite_inertia_tensor_is_named(robot: Robot, tmp_path: Path) -> None:
    """A negative ixx (izz fine) still raises ModelError naming the link."""
    path = _write_variant(robot, tmp_path, r'ixx="0.00218"', 'ixx="-0.00218"')
    with pytest.raises(ModelError, match=r"'upper_leg'.*inertia"):
        load_robot(path)


def test_missing_file_raises(tmp_path: Path) -> None:
    """A path that does not exist raises ModelError naming it."""
    missing = tmp_path / "nowhere.urdf"
    with pytest.raises(ModelError, match="nowhere.urdf"):
        load_robot(missing)


def test_unparsable_file_raises(tmp_path: Path) -> None:
    """A file that is not a URDF raises ModelError, not a Pinocchio traceback."""
    path = tmp_path / "broken.urdf"
    path.write_text('<robot name="x"><link')
    with pytest.raises(ModelError, match="broken.urdf"):
        load_robot(path)


# ---------------------------------------------------------------- check_configuration


def _limits(robot: Robot, joint: str) -> tuple[int, float, float]:
    model = robot.model
    iq = model.joints[model.getJointId(joint)].idx_q
    return iq, float(model.lowerPositionLimit[iq]), float(model.upperPositionLimit[iq])


@pytest.fixture
def valid_q() -> np.ndarray:
    """A bent-knee stance configuration inside the limits."""
    return paper_to_q(math.radians(64.0), math.radians(-39.0), math.radians(80.0), 0.3, 0.0)


def test_valid_configuration_and_limits_inclusive(robot: Robot, valid_q: np.ndarray) -> None:
    """Valid states pass, including joints exactly at their limits."""
    check_configuration(robot, valid_q, np.zeros(robot.model.nv))
    for joint in ("knee", "hip"):
        iq, lo, hi = _limits(robot, joint)
        for bound in (lo, hi):
            q = valid_q.copy()
            q[iq] = bound
            check_configuration(robot, q)


@pytest.mark.parametrize("index", range(6))
@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_q_raises(robot: Robot, valid_q: np.ndarray, index: int, bad: float) -> None:
    """NaN or infinity anywhere in q raises ConfigurationError."""
    q = valid_q.copy()
    q[index] = bad
    with pytest.raises(ConfigurationError, match="NaN or infinity"):
        check_configuration(robot, q)


@pytest.mark.parametrize("joint", ["knee", "hip"])
@pytest.mark.parametrize("side", ["upper", "lower"])
def test_joint_beyond_limit_names_joint_and_excess(
    robot: Robot, valid_q: np.ndarray, joint: str, side: str
) -> None:
    """A joint past its limit raises ConfigurationError naming the joint and the excess."""
    iq, lo, hi = _limits(robot, joint)
    excess = 0.1234  # rad
    q = valid_q.copy()
    q[iq] = hi + excess if side == "upper" else lo - excess
    with pytest.raises(ConfigurationError) as info:
        check_configuration(robot, q)
    message = str(info.value)
    assert joint in message, message
    # the excess as a number of its own (not the tail of a larger one such as 177.070)
    assert re.search(rf"(?<![\d.]){math.degrees(excess):.3f} deg", message), message


@pytest.mark.parametrize("factor", [0.99, 1.01, 0.0])
def test_non_unit_cos_sin_raises(robot: Robot, valid_q: np.ndarray, factor: float) -> None:
    """(cos theta1, sin theta1) off the unit circle raises ConfigurationError."""
    q = valid_q.copy()
    q[2:4] *= factor
    with pytest.raises(ConfigurationError, match="unit"):
        check_configuration(robot, q)


def test_wrong_shapes_and_bad_velocity_raise(robot: Robot, valid_q: np.ndarray) -> None:
    """q or v of the wrong size, and a NaN velocity, raise ConfigurationError."""
    with pytest.raises(ConfigurationError, match="shape"):
        check_configuration(robot, valid_q[:5])
    with pytest.raises(ConfigurationError, match="shape"):
        check_configuration(robot, valid_q, np.zeros(6))
    v = np.zeros(robot.model.nv)
    v[3] = math.nan
    with pytest.raises(ConfigurationError, match="NaN"):
        check_configuration(robot, valid_q, v)
