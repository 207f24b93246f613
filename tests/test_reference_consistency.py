"""Kinematic consistency of references (theta vs chord direction, v vs chord speed, omega vs
theta') and their re-derivation from x, y; the authors' file (skipped when absent)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from canloop.cli import main
from canloop.scenarios import load_scenario
from core.errors import CanloopError
from core.reference import ReferenceTrajectory
from core.reference_consistency import check_consistency, gaussian_smooth, rederive_from_xy


def _circle(n: int = 400, radius: float = 20.0, speed: float = 4.0) -> ReferenceTrajectory:
    t = np.arange(n) * 0.1
    angle = speed / radius * t
    return ReferenceTrajectory(
        t=t, x=radius * np.sin(angle), y=radius * (1 - np.cos(angle)), yaw=angle,
        speed=np.full(n, speed), yaw_rate=np.full(n, speed / radius), accel=np.zeros(n),
        yaw_accel=np.zeros(n), ts=0.1,
    )  # fmt: skip


def test_a_consistent_reference_passes_and_planned_ones_too() -> None:
    report = check_consistency(_circle())
    assert report.consistent and report.heading_max < 1e-3 and report.speed_max < 1e-3
    assert check_consistency(load_scenario("paper").build_reference()).consistent


def test_each_mismatch_is_reported() -> None:
    good = _circle()
    rotated = dataclasses.replace(good, yaw=good.yaw + math.radians(5.0))
    report = check_consistency(rotated)
    assert not report.consistent
    assert math.degrees(report.heading_max) == pytest.approx(5.0, abs=0.01)
    fast = check_consistency(dataclasses.replace(good, speed=good.speed * 1.1))
    assert fast.speed_max == pytest.approx(0.4, abs=1e-3) and fast.heading_max < 1e-3
    spinning = check_consistency(dataclasses.replace(good, yaw_rate=good.yaw_rate + 0.1))
    assert spinning.yaw_rate_max == pytest.approx(0.1, abs=1e-6)
    assert "NOT kinematically consistent" in spinning.summary()


def test_rederivation_recovers_the_kinematics_from_x_y() -> None:
    good = _circle()
    noisy = dataclasses.replace(good, yaw=good.yaw + 0.05, speed=good.speed * 1.2,
                                yaw_rate=good.yaw_rate * 0.5)  # fmt: skip
    derived = rederive_from_xy(noisy, smoothing=0.0)
    inner = slice(2, -2)
    assert np.allclose(derived.speed[inner], 4.0, atol=1e-3)
    assert np.allclose(derived.yaw[inner], good.yaw[inner], atol=1e-4)
    assert np.allclose(derived.yaw_rate[inner], 0.2, atol=1e-3)
    assert np.array_equal(derived.x, noisy.x) and np.array_equal(derived.y, noisy.y)


def test_gaussian_smoothing_keeps_straight_lines_to_the_ends() -> None:
    line = 3.0 * np.arange(50.0) + 1.0
    assert np.allclose(gaussian_smooth(line, 2.0), line)


def test_derive_options_are_checked(tmp_path: Path) -> None:
    base = '[reference]\nfile = "r.csv"\n'
    (tmp_path / "r.csv").write_text("t,x,y,yaw,speed,yaw_rate\n0,0,0,0,1,0\n0.1,0.1,0,0,1,0\n")
    for extra, message in (('derive = "spline"\n', "reference.derive"),
                           ("smoothing = 0.2\n", 'only for derive = "xy"'),
                           ('derive = "xy"\nsmoothing = -1\n', "reference.smoothing")):  # fmt: skip
        path = tmp_path / "s.toml"
        path.write_text(base + extra)
        with pytest.raises(CanloopError, match=message):
            load_scenario(path)


def _authors_or_skip():
    try:
        scenario = load_scenario("authors_city")
        scenario.build_reference()
    except CanloopError as error:
        pytest.skip(f"authors' data not available: {error}")
    return scenario


def test_authors_file_is_inconsistent_and_rederived_by_default(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    scenario = _authors_or_skip()
    report = scenario.reference_consistency()
    assert report is not None and not report.consistent
    assert report.speed_max > 0.3 and math.degrees(report.heading_max) > 1.0
    assert scenario.reference.derive == "xy"
    assert check_consistency(scenario.build_reference()).speed_max < report.speed_max / 3
    assert main(["sim", "--scenario", "authors_city", "--steps", "3", "--no-plots", "-o",
                 str(tmp_path / "run")]) == 0  # fmt: skip
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "re-derived from x, y" in err
