"""Reference trajectories: the type, CSV import/export and the authors' planner file."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from data_support import AUTHORS_FILE_NAME, require_shared_file

from core.planner import plan_reference
from core.reference import ReferenceTrajectory, wrap_angle
from core.reference_io import read_authors_file, read_reference_csv, write_reference_csv


@pytest.fixture
def authors_file() -> Path:
    """The authors' planner file from the shared data (tests/data_support.py)."""
    return require_shared_file(AUTHORS_FILE_NAME)


def straight(n: int = 5, ts: float = 0.1, **overrides: object) -> dict[str, object]:
    """Columns of a trajectory along +x at 2 m/s."""
    t = np.arange(n) * ts
    columns: dict[str, object] = {
        "t": t, "x": 2.0 * t, "y": np.zeros(n), "yaw": np.zeros(n), "speed": np.full(n, 2.0),
        "yaw_rate": np.zeros(n), "accel": np.zeros(n), "yaw_accel": np.zeros(n), "ts": ts,
    }
    columns.update(overrides)
    return columns


def test_sample_wraps_yaw_and_keeps_fields() -> None:
    yaw = np.linspace(0.0, 4.0 * math.pi, 41)  # continuous, two turns
    reference = ReferenceTrajectory(**straight(41, yaw=yaw, yaw_rate=np.full(41, math.pi)))
    for k in range(len(reference)):
        sample = reference.sample(k)
        assert -math.pi <= sample.yaw < math.pi
        assert math.isclose(math.cos(sample.yaw), math.cos(yaw[k]), abs_tol=1e-12)
        assert math.isclose(math.sin(sample.yaw), math.sin(yaw[k]), abs_tol=1e-12)
        assert sample.t == pytest.approx(0.1 * k, abs=1e-12)
        assert sample.yaw_rate == math.pi
    assert wrap_angle(math.pi) == -math.pi
    assert reference.duration == pytest.approx(4.0, abs=1e-12)
    with pytest.raises(IndexError):
        reference.sample(41)
    with pytest.raises(IndexError):
        reference.sample(-1)


def test_arrays_are_read_only() -> None:
    reference = ReferenceTrajectory(**straight())
    with pytest.raises(ValueError):
        reference.x[0] = 1.0


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"x": np.zeros(4)}, "x has 4 samples"),
        ({"speed": np.array([0, 1, np.nan, 1, 1.0])}, r"speed\[2\] is not finite"),
        ({"yaw": np.array([0, 0, 4.0, 4, 4])}, "unwrapped"),
        ({"t": np.array([0, 0.1, 0.2, 0.35, 0.4])}, "advance by ts"),
        ({"ts": 0.0}, "ts must be"),
        ({"ts": math.nan}, "ts must be"),
        ({"x": np.zeros((5, 1))}, "1-D"),
    ],
)
def test_invalid_trajectory_raises(overrides: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        ReferenceTrajectory(**straight(**overrides))


def test_csv_round_trip_is_exact(tmp_path: Path) -> None:
    reference = plan_reference([(0.0, 0.0), (40.0, 0.0), (40.0, 40.0)], closed=False)
    path = tmp_path / "ref.csv"
    write_reference_csv(reference, path)
    assert path.read_text().splitlines()[0] == "t,x,y,yaw,speed,yaw_rate,accel,yaw_accel"
    assert read_reference_csv(path) == reference  # %.17g round-trips doubles


def test_csv_without_t_and_derivatives(tmp_path: Path) -> None:
    """accel and yaw_accel are derived by central differences: exact for v linear and
    omega quadratic in t at inner samples; one-sided (first order) at the two ends."""
    ts = 0.1
    t = np.arange(20) * ts
    speed = 1.0 + 0.5 * t
    yaw_rate = 0.2 * t**2
    yaw = 0.2 * t**3 / 3
    path = tmp_path / "ref.csv"
    lines = ["# user reference, SI units", "x,y,yaw,speed,yaw_rate"]
    lines += [f"{k},0,{yaw[k]:.17g},{speed[k]:.17g},{yaw_rate[k]:.17g}" for k in range(20)]
    path.write_text("\n".join(lines) + "\n")
    reference = read_reference_csv(path, ts=ts)
    np.testing.assert_allclose(reference.t, t, atol=1e-12)
    np.testing.assert_allclose(reference.accel, 0.5, atol=1e-9)
    np.testing.assert_allclose(reference.yaw_accel[1:-1], 0.4 * t[1:-1], atol=1e-9)
    # one-sided at the ends: error = 0.2 * ts (the omitted second-order term of t^2)
    assert reference.yaw_accel[0] == pytest.approx(0.0 + 0.2 * ts, abs=1e-9)


def test_csv_unwraps_yaw(tmp_path: Path) -> None:
    yaw = np.array([3.0, 3.1, -3.1, -3.0])  # crosses +-pi
    path = tmp_path / "ref.csv"
    rows = [f"{0.1 * k:.17g},0,0,{yaw[k]:.17g},1,1" for k in range(4)]
    path.write_text("t,x,y,yaw,speed,yaw_rate\n" + "\n".join(rows) + "\n")
    reference = read_reference_csv(path)
    assert np.max(np.abs(np.diff(reference.yaw))) < 0.2
    assert reference.ts == pytest.approx(0.1, abs=1e-15)


@pytest.mark.parametrize(
    ("text", "ts", "message"),
    [
        ("", None, "empty file"),
        ("t,x,y,yaw,speed,omega\n0,0,0,0,0,0\n", None, "unknown column 'omega'"),
        ("t,x,y,yaw,speed\n0,0,0,0,0\n", None, "missing column.*yaw_rate"),
        ("x,y,yaw,speed,yaw_rate\n0,0,0,0,0\n", None, "missing column.*t.*pass ts"),
        ("t,x,y,yaw,speed,yaw_rate\n0,0,0,0,0,0\n0.1,0,0,0,abc,0\n", None,
         r":3: column 'speed': 'abc' is not a number"),
        ("t,x,y,yaw,speed,yaw_rate\n0,0,0,0,0,0\n0.1,0,0,0,0\n", None, ":3: 5 values"),
        ("t,x,y,yaw,speed,yaw_rate\n0,0,0,0,0,0\n0.1,0,0,0,0,0\n0.3,0,0,0,0,0\n0.4,0,0,0,0,0\n",
         None, ":4: column 't' is not uniformly spaced"),
        ("t,x,y,yaw,speed,yaw_rate\n0,0,0,0,0,0\n0.2,0,0,0,0,0\n", 0.1, "step 0.2 s, but ts"),
        ("t,x,y,yaw,speed,yaw_rate\n0,0,0,0,0,0\n0.1,0,0,0,nan,0\n", None, "not finite"),
        ("t,x,y,yaw,speed,yaw_rate\n", None, "no data rows"),
        ("t,x,x,yaw,speed,yaw_rate\n0,0,0,0,0,0\n", None, "duplicate column"),
    ],
)
def test_bad_csv_gives_one_line_value_error(
    tmp_path: Path, text: str, ts: float | None, message: str
) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=message) as info:
        read_reference_csv(path, ts=ts)
    assert "\n" not in str(info.value) and str(path) in str(info.value)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="file not found"):
        read_reference_csv(tmp_path / "none.csv", ts=0.1)


def write_authors(path: Path, rows: list[list[float]]) -> None:
    path.write_text("\n".join(",".join(f"{v:.17g}" for v in row) for row in rows) + "\n")


def test_authors_format_on_a_synthetic_file(tmp_path: Path) -> None:
    """A circle of radius 10 m at 2 m/s in the authors' layout (rows x, y, theta, v,
    steering, omega): read back with t from 0 at start_column, derivatives from neighbours."""
    n, ts = 50, 0.1
    t = np.arange(n) * ts
    theta = 0.2 * t
    wrapped = np.angle(np.exp(1j * theta))
    rows = [list(10 * np.sin(theta)), list(10 - 10 * np.cos(theta)), list(wrapped),
            [2.0] * n, [0.1] * n, list(0.2 + 0.01 * t)]
    path = tmp_path / "authors.txt"
    write_authors(path, rows)
    reference = read_authors_file(path, start_column=11, ts=ts)
    assert len(reference) == n - 10
    assert reference.t[0] == 0.0 and reference.ts == ts
    assert reference.x[0] == rows[0][10]
    np.testing.assert_allclose(reference.yaw, theta[10:], atol=1e-12)  # unwrapped
    np.testing.assert_allclose(reference.yaw_accel, 0.01, atol=1e-9)  # linear omega: exact
    np.testing.assert_allclose(reference.accel, 0.0, atol=1e-12)


@pytest.mark.parametrize(
    ("mutate", "kwargs", "message"),
    [
        (lambda rows: rows[:5], {}, "5 non-empty rows, expected 6"),
        (lambda rows: [rows[0], rows[1], rows[2][:-1], *rows[3:]], {}, ":3: 3 columns"),
        (lambda rows: rows, {"start_column": 5}, r"start_column must be an integer in 1\.\.4"),
        (lambda rows: rows, {"start_column": 0}, "start_column"),
        (lambda rows: rows, {"ts": -0.1}, "ts must be"),
    ],
)
def test_bad_authors_file(tmp_path: Path, mutate, kwargs: dict, message: str) -> None:
    rows = [[0.0, 0.1, 0.2, 0.3] for _ in range(6)]
    path = tmp_path / "authors.txt"
    write_authors(path, mutate(rows))
    with pytest.raises(ValueError, match=message):
        read_authors_file(path, **kwargs)


def test_authors_file_non_numeric_cell(tmp_path: Path) -> None:
    path = tmp_path / "authors.txt"
    path.write_text("0,1\n0,1\n0,1\n0,x\n0,1\n0,1\n")
    with pytest.raises(ValueError, match=r":4 \(speed\), column 2: 'x' is not a number"):
        read_authors_file(path)


# ----------------------------------------------------------------- the real authors' file
def test_authors_file_shape_and_speed_range(authors_file: Path) -> None:
    reference = read_authors_file(authors_file)
    assert len(reference) == 2525
    assert reference.duration == pytest.approx(252.4, abs=1e-9)
    # the README rounds the top speed to 17.5 m/s; the file's maximum is 17.536 m/s
    assert reference.speed.min() == 0.0
    assert 17.5 <= reference.speed.max() <= 17.6
    assert np.max(np.abs(np.diff(reference.yaw))) < 0.05  # unwrapped (one +-pi crossing)


def test_authors_file_integrates_eq2_backward_euler(authors_file: Path) -> None:
    """What the real data shows: each column k is the previous one advanced by one backward-
    Euler step of eq. 2 with column k's own v, theta, omega:

        x_k = x_{k-1} + Ts v_k cos(theta_k),  y_k likewise,  theta_k = theta_{k-1} + Ts omega_k

    to within the file's rounding to 5 significant digits. The tolerance is that rounding,
    per sample: half a unit in the 5th digit of each printed value (x_k, x_{k-1}, v_k,
    theta_k), propagated. The forward-Euler pairing (v_{k-1}, theta_{k-1}) misses by up to
    8 cm, far outside it.
    """
    table = np.loadtxt(authors_file, delimiter=",")
    x, y, theta, v, _steering, omega = table
    ts = 0.1

    def half_digit(values: np.ndarray) -> np.ndarray:
        """Half a unit in the 5th significant digit of each value (0 stays exact)."""
        magnitude = np.floor(np.log10(np.maximum(np.abs(values), 1e-300)))
        return np.where(values == 0.0, 0.0, 0.5 * 10.0 ** (magnitude - 4))

    bound_x = half_digit(x[1:]) + half_digit(x[:-1]) + ts * (half_digit(v[1:])
                                                             + v[1:] * half_digit(theta[1:]))
    bound_y = half_digit(y[1:]) + half_digit(y[:-1]) + ts * (half_digit(v[1:])
                                                             + v[1:] * half_digit(theta[1:]))
    residual_x = np.diff(x) - ts * v[1:] * np.cos(theta[1:])
    residual_y = np.diff(y) - ts * v[1:] * np.sin(theta[1:])
    assert np.all(np.abs(residual_x) <= bound_x * 1.01)
    assert np.all(np.abs(residual_y) <= bound_y * 1.01)
    forward = np.hypot(np.diff(x) - ts * v[:-1] * np.cos(theta[:-1]),
                       np.diff(y) - ts * v[:-1] * np.sin(theta[:-1]))
    assert forward.max() > 0.05
    residual_theta = np.angle(np.exp(1j * (np.diff(theta) - ts * omega[1:])))
    bound_theta = half_digit(theta[1:]) + half_digit(theta[:-1]) + ts * half_digit(omega[1:])
    assert np.all(np.abs(residual_theta) <= bound_theta * 1.01)


def test_authors_file_steering_row_uses_0758_m(authors_file: Path) -> None:
    """Another finding: omega = v tan(alpha) / l holds with l = 0.758 m (the CoG-to-front
    distance a of the authors' car), not the wheelbase 1.794 m. 0.1 % covers the rounding
    of alpha (~1e-2 rad with 5 digits: relative 1e-4) and omega for |omega| > 0.01 rad/s."""
    _x, _y, _theta, v, alpha, omega = np.loadtxt(authors_file, delimiter=",")
    turning = (v > 1.0) & (np.abs(omega) > 0.01)
    implied = v[turning] * np.tan(alpha[turning]) / omega[turning]
    np.testing.assert_allclose(implied, 0.758, rtol=1e-3)


def test_authors_start_column_cuts_after_deriving(authors_file: Path) -> None:
    full = read_authors_file(authors_file)
    cut = read_authors_file(authors_file, start_column=1670)
    assert len(cut) == 2525 - 1669 and cut.t[0] == 0.0
    assert cut.x[0] == full.x[1669] and cut.accel[0] == full.accel[1669]
    assert cut.yaw[0] == full.yaw[1669]
