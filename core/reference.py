"""Reference trajectories: the virtual car d sampled at Ts (paper eq. 2, Section IV).

A :class:`ReferenceTrajectory` is the planner's output and the controllers' input: per sample
k (t_k = t_0 + k Ts) the pose x, y, yaw of the virtual car, its speed v, yaw rate omega and
their derivatives v_dot, omega_dot, in standard axes (x' = v cos yaw, y' = v sin yaw,
yaw' = omega). Yaw is stored unwrapped (continuous); :meth:`ReferenceTrajectory.sample`
wraps it to [-pi, pi).

Two import formats:

- CSV (:meth:`ReferenceTrajectory.parse_csv`; files: :mod:`core.reference_io`): a header
  naming the columns ``t, x, y, yaw, speed, yaw_rate, accel, yaw_accel`` (any order, SI
  units, ``#`` comment lines allowed).
  ``t`` may be left out when ``ts`` is given (else ts = the median step of ``t`` to 12
  significant digits; the steps must agree with it to 1e-6 relative). ``accel`` and
  ``yaw_accel`` may be left out and are then derived from ``speed`` and ``yaw_rate`` by finite
  differences (``numpy.gradient``: second-order central differences inside, first-order
  one-sided at the two ends).
- The authors' planner file (:meth:`ReferenceTrajectory.parse_authors`): 6 comma-separated
  rows x N columns, rows x, y, theta, v, steering, omega; one column per sample at Ts.
  v_dot and omega_dot are derived as above; the steering row must be numeric and is dropped.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass, fields

import numpy as np

from core.types import ReferenceSample

#: Columns of the CSV format, in the order :meth:`ReferenceTrajectory.csv_text` writes them.
CSV_COLUMNS: tuple[str, ...] = ("t", "x", "y", "yaw", "speed", "yaw_rate", "accel", "yaw_accel")
#: Columns a CSV must have (``t`` is needed unless ``ts`` is given).
CSV_REQUIRED: tuple[str, ...] = ("x", "y", "yaw", "speed", "yaw_rate")
#: Relative tolerance on the spacing of a CSV's ``t`` column against its mean step.
TIME_STEP_TOLERANCE = 1e-6
#: Rows of the authors' file, in order (the steering row is not part of the trajectory).
AUTHORS_ROWS: tuple[str, ...] = ("x", "y", "yaw", "speed", "steering", "yaw_rate")

_ARRAY_FIELDS: tuple[str, ...] = ("t", "x", "y", "yaw", "speed", "yaw_rate", "accel", "yaw_accel")


def wrap_angle(angle: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def derivative(values: np.ndarray, ts: float) -> np.ndarray:
    """d(values)/dt at each sample: central differences inside, one-sided at the ends."""
    if len(values) < 2:
        return np.zeros_like(values)
    return np.gradient(values, ts)


@dataclass(frozen=True)
class ReferenceTrajectory:
    """Sub-waypoints of the virtual car at a fixed sample time ``ts`` [s].

    Arrays (float64, equal length >= 1, read-only): t [s], x [m], y [m], yaw [rad, unwrapped],
    speed [m/s], yaw_rate [rad/s], accel [m/s^2], yaw_accel [rad/s^2].
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    speed: np.ndarray
    yaw_rate: np.ndarray
    accel: np.ndarray
    yaw_accel: np.ndarray
    ts: float

    def __post_init__(self) -> None:
        if not (isinstance(self.ts, int | float) and math.isfinite(self.ts) and self.ts > 0.0):
            raise ValueError(f"ts must be a finite number > 0, got {self.ts!r}")
        object.__setattr__(self, "ts", float(self.ts))
        length = None
        for name in _ARRAY_FIELDS:
            array = np.array(getattr(self, name), dtype=np.float64)
            if array.ndim != 1:
                raise ValueError(f"{name} must be a 1-D array, got shape {array.shape}")
            if length is None:
                length = len(array)
                if length == 0:
                    raise ValueError("a reference trajectory needs at least one sample")
            elif len(array) != length:
                raise ValueError(f"{name} has {len(array)} samples, t has {length}")
            bad = np.flatnonzero(~np.isfinite(array))
            if bad.size:
                raise ValueError(f"{name}[{bad[0]}] is not finite ({array[bad[0]]})")
            array.setflags(write=False)
            object.__setattr__(self, name, array)
        steps = np.diff(self.t)
        if steps.size and np.max(np.abs(steps - self.ts)) > TIME_STEP_TOLERANCE * self.ts + 1e-9:
            k = int(np.argmax(np.abs(steps - self.ts)))
            raise ValueError(
                f"t must advance by ts = {self.ts} s per sample; t[{k + 1}] - t[{k}] = {steps[k]}"
            )
        jumps = np.flatnonzero(np.abs(np.diff(self.yaw)) > math.pi)
        if jumps.size:
            k = int(jumps[0])
            raise ValueError(f"yaw must be unwrapped; it jumps by more than pi at sample {k + 1}")

    def __len__(self) -> int:
        return len(self.t)

    @property
    def duration(self) -> float:
        """Time from the first to the last sample [s]."""
        return float(self.t[-1] - self.t[0])

    def sample(self, k: int) -> ReferenceSample:
        """Sub-waypoint k (0 <= k < len) as a :class:`ReferenceSample`, yaw in [-pi, pi)."""
        if not 0 <= k < len(self.t):
            raise IndexError(f"sample {k} out of range (0..{len(self.t) - 1})")
        return ReferenceSample(
            x=float(self.x[k]),
            y=float(self.y[k]),
            yaw=wrap_angle(float(self.yaw[k])),
            speed=float(self.speed[k]),
            yaw_rate=float(self.yaw_rate[k]),
            accel=float(self.accel[k]),
            yaw_accel=float(self.yaw_accel[k]),
            t=float(self.t[k]),
        )

    # ------------------------------------------------------------------ CSV
    def csv_text(self) -> str:
        """The CSV format (header ``t,x,y,yaw,...``; 17 significant digits: a reload is exact)."""
        table = np.column_stack([getattr(self, name) for name in CSV_COLUMNS])
        buffer = io.StringIO()
        np.savetxt(buffer, table, delimiter=",", fmt="%.17g", header=",".join(CSV_COLUMNS),
                   comments="")
        return buffer.getvalue()

    @classmethod
    def parse_csv(
        cls, text: str, source: str = "<csv>", ts: float | None = None
    ) -> ReferenceTrajectory:
        """Parse a CSV of sampled references (see the module docstring for the format).

        ``ts`` is required when the text has no ``t`` column; when both are present they must
        agree. Yaw is unwrapped. ValueError (one line: source, line, column) on bad input.
        Reading files is the caller's job (core.reference_io): this module does no I/O.
        """
        path = source
        lines = text.splitlines()
        numbered = [
            (number, line.strip())
            for number, line in enumerate(lines, start=1)
            if line.strip() and not line.lstrip().startswith("#")
        ]
        if not numbered:
            raise ValueError(f"{path}: empty file (expected a header line {','.join(CSV_COLUMNS)})")
        header_line, header = numbered[0]
        columns = [name.strip() for name in header.split(",")]
        for name in columns:
            if name not in CSV_COLUMNS:
                raise ValueError(
                    f"{path}:{header_line}: unknown column {name!r} "
                    f"(expected some of {','.join(CSV_COLUMNS)})"
                )
        if len(set(columns)) != len(columns):
            raise ValueError(f"{path}:{header_line}: duplicate column in header {header!r}")
        missing = [name for name in CSV_REQUIRED if name not in columns]
        if "t" not in columns and ts is None:
            missing.insert(0, "t")
        if missing:
            raise ValueError(
                f"{path}:{header_line}: missing column(s) {','.join(missing)}"
                + (" (or pass ts)" if "t" in missing else "")
            )
        rows: list[list[float]] = []
        for number, line in numbered[1:]:
            cells = [cell.strip() for cell in line.split(",")]
            if len(cells) != len(columns):
                raise ValueError(
                    f"{path}:{number}: {len(cells)} values, the header has {len(columns)} columns"
                )
            row = []
            for name, cell in zip(columns, cells, strict=True):
                row.append(_parse_number(cell, f"{path}:{number}: column {name!r}"))
            rows.append(row)
        if not rows:
            raise ValueError(f"{path}: no data rows after the header")
        table = np.array(rows, dtype=np.float64)
        data = {name: table[:, j] for j, name in enumerate(columns)}
        if "t" in data:
            t = data["t"]
            steps = np.diff(t)
            step = float(f"{np.median(steps):.12g}") if steps.size else ts
            if step is None or step <= 0.0:
                raise ValueError(f"{path}: column 't' must increase (or pass ts for one row)")
            if ts is not None and abs(step - ts) > TIME_STEP_TOLERANCE * ts:
                raise ValueError(f"{path}: column 't' has step {step:g} s, but ts = {ts:g} s")
            bad = np.flatnonzero(np.abs(steps - step) > TIME_STEP_TOLERANCE * step + 1e-9)
            if bad.size:
                k = int(bad[0]) + 1
                raise ValueError(
                    f"{path}:{numbered[k + 1][0]}: column 't' is not uniformly spaced "
                    f"(step {steps[k - 1]:g} s, expected {step:g} s)"
                )
            ts = step
        else:
            assert ts is not None
            t = np.arange(len(table)) * ts
        if not (math.isfinite(ts) and ts > 0.0):
            raise ValueError(f"{path}: ts must be a finite number > 0, got {ts!r}")
        speed, yaw_rate = data["speed"], data["yaw_rate"]
        return cls(
            t=t,
            x=data["x"],
            y=data["y"],
            yaw=np.unwrap(data["yaw"]),
            speed=speed,
            yaw_rate=yaw_rate,
            accel=data["accel"] if "accel" in data else derivative(speed, ts),
            yaw_accel=data["yaw_accel"] if "yaw_accel" in data else derivative(yaw_rate, ts),
            ts=ts,
        )

    # ------------------------------------------------------- authors' file
    @classmethod
    def parse_authors(
        cls, text: str, source: str = "<authors>", start_column: int = 1, ts: float = 0.1
    ) -> ReferenceTrajectory:
        """Parse the authors' planner format (6 rows x N columns, see the module docstring).

        ``start_column`` is 1-based (their scripts start at 5, 1670 or 2320); t starts at 0
        there. v_dot and omega_dot are derived on the whole file, then cut, so the first
        sample's derivative uses its real neighbours. Yaw is unwrapped.
        """
        path = source
        if not (isinstance(ts, int | float) and math.isfinite(ts) and ts > 0.0):
            raise ValueError(f"ts must be a finite number > 0, got {ts!r}")
        lines = [line for line in text.splitlines() if line.strip()]
        if len(lines) != len(AUTHORS_ROWS):
            raise ValueError(
                f"{path}: {len(lines)} non-empty rows, expected {len(AUTHORS_ROWS)} "
                f"({', '.join(AUTHORS_ROWS)})"
            )
        rows: list[list[float]] = []
        for number, (name, line) in enumerate(zip(AUTHORS_ROWS, lines, strict=True), start=1):
            cells = line.strip().rstrip(",").split(",")
            rows.append([
                _parse_number(cell.strip(), f"{path}:{number} ({name}), column {column}")
                for column, cell in enumerate(cells, start=1)
            ])
        count = len(rows[0])
        for number, row in enumerate(rows, start=1):
            if len(row) != count:
                raise ValueError(f"{path}:{number}: {len(row)} columns, row 1 has {count}")
        if not isinstance(start_column, int) or not 1 <= start_column <= count:
            raise ValueError(f"{path}: start_column must be an integer in 1..{count}, "
                             f"got {start_column!r}")
        table = np.array(rows, dtype=np.float64)
        x, y, yaw, speed, _steering, yaw_rate = table
        accel = derivative(speed, ts)
        yaw_accel = derivative(yaw_rate, ts)
        cut = slice(start_column - 1, None)
        n = count - (start_column - 1)
        return cls(
            t=np.arange(n) * float(ts),
            x=x[cut],
            y=y[cut],
            yaw=np.unwrap(yaw)[cut],
            speed=speed[cut],
            yaw_rate=yaw_rate[cut],
            accel=accel[cut],
            yaw_accel=yaw_accel[cut],
            ts=ts,
        )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ReferenceTrajectory):
            return NotImplemented
        return self.ts == other.ts and all(
            np.array_equal(getattr(self, f.name), getattr(other, f.name))
            for f in fields(self)
            if f.name != "ts"
        )

    __hash__ = None  # type: ignore[assignment]  # arrays are not hashable


def _parse_number(cell: str, where: str) -> float:
    try:
        value = float(cell)
    except ValueError:
        raise ValueError(f"{where}: {cell!r} is not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"{where}: {cell!r} is not finite")
    return value
