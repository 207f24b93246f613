"""Run folder: all signals per step in a documented columnar file, plus metadata.

Layout of a run folder (see docs/run_format.md):

- ``signals.csv``   one row per sample, one column per signal (SI units), floats written with
                    17 significant digits so that a reload is bit-exact;
- ``columns.json``  name, unit and description of every column;
- ``run.json``      scenario, law, gains, options, seeds, versions, completion status;
- ``metrics.json`` / ``metrics.md``  the figures of :mod:`core.metrics`;
- ``plots/``        the PNGs of :mod:`canloop.plots`.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from core.errors import CanloopError

#: Every column of ``signals.csv``: name -> (unit, description). Order is the file's order.
COLUMNS: dict[str, tuple[str, str]] = {
    "t": ("s", "Sample time t_k = k Ts"),
    "x_true": ("m", "True x of the rear-axle centre"),
    "y_true": ("m", "True y of the rear-axle centre"),
    "yaw_true": ("rad", "True yaw, wrapped to [-pi, pi)"),
    "speed_true": ("m/s", "True longitudinal speed"),
    "yaw_rate_true": ("rad/s", "True yaw rate"),
    "steering_angle": ("rad", "Actual front steering angle (after filter and limits)"),
    "x_meas": ("m", "Measured x given to the controller"),
    "y_meas": ("m", "Measured y given to the controller"),
    "yaw_meas": ("rad", "Measured yaw given to the controller"),
    "speed_meas": ("m/s", "Measured speed given to the controller"),
    "yaw_rate_meas": ("rad/s", "Measured yaw rate given to the controller"),
    "x_ref": ("m", "Reference x_d"),
    "y_ref": ("m", "Reference y_d"),
    "yaw_ref": ("rad", "Reference yaw theta_d, wrapped to [-pi, pi)"),
    "speed_ref": ("m/s", "Reference speed v_d"),
    "yaw_rate_ref": ("rad/s", "Reference yaw rate omega_d"),
    "accel_ref": ("m/s2", "Reference acceleration v_dot_d"),
    "yaw_accel_ref": ("rad/s2", "Reference yaw acceleration omega_dot_d"),
    "longitudinal_error": ("m", "True pose error along the reference heading (eq. 3, x_e)"),
    "lateral_error": ("m", "True pose error left of the reference heading (eq. 3, y_e)"),
    "heading_error": ("rad", "True yaw minus reference yaw, wrapped (theta_e)"),
    "steering_cmd": ("rad", "Commanded steering angle phi_c"),
    "speed_cmd": ("m/s", "Commanded speed v_c"),
    "ctrl_xe": ("m", "x_e as seen by the controller (its own frame, measured pose)"),
    "ctrl_ye": ("m", "y_e as seen by the controller"),
    "ctrl_theta_e": ("rad", "theta_e as seen by the controller"),
    "s1": ("m/s", "Sliding surface s1 (eq. 11; 0 for Lyapunov)"),
    "s2": ("m/s", "Sliding surface s2 (eq. 12; 0 for Lyapunov)"),
    "omega_cmd": ("rad/s", "Yaw-rate command before the steering conversion"),
    "status": ("", "Controller status bit field (docs/equations.md)"),
}


@dataclass
class SignalLog:
    """Preallocated columns, filled one sample at a time on the hot path."""

    capacity: int

    def __post_init__(self) -> None:
        self.data = np.full((self.capacity, len(COLUMNS)), np.nan)
        self.rows = 0
        self.index = {name: i for i, name in enumerate(COLUMNS)}

    def append(self, row: np.ndarray) -> None:
        self.data[self.rows] = row
        self.rows += 1

    def columns(self) -> dict[str, np.ndarray]:
        return {name: self.data[: self.rows, i] for name, i in self.index.items()}


def write_signals(folder: Path, columns: Mapping[str, np.ndarray]) -> Path:
    """Write ``signals.csv`` and ``columns.json``; returns the CSV path."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "signals.csv"
    names = list(columns)
    table = np.column_stack([np.asarray(columns[n], dtype=float) for n in names])
    with path.open("w", newline="") as handle:
        handle.write(",".join(names) + "\n")
        np.savetxt(handle, table, delimiter=",", fmt="%.17g")
    meta = {n: {"unit": COLUMNS[n][0], "description": COLUMNS[n][1]} for n in names}
    (folder / "columns.json").write_text(json.dumps(meta, indent=2) + "\n")
    return path


def read_signals(folder: Path) -> dict[str, np.ndarray]:
    """Read the columns of a run folder (or of a ``signals.csv`` path)."""
    path = folder if folder.suffix == ".csv" else folder / "signals.csv"
    if not path.is_file():
        raise CanloopError(f"{path}: no such run (expected a run folder with signals.csv)")
    with path.open(newline="") as handle:
        header = next(csv.reader(handle), None)
    if not header:
        raise CanloopError(f"{path}: empty signals file")
    missing = [n for n in ("t", "x_true", "y_true", "x_ref", "y_ref") if n not in header]
    if missing:
        raise CanloopError(f"{path}: not a canloop signals file (missing {', '.join(missing)})")
    try:
        table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except ValueError as error:
        raise CanloopError(f"{path}: corrupt signals file ({error})") from None
    if table.shape[1] != len(header):
        raise CanloopError(f"{path}: {table.shape[1]} values per row, header has {len(header)}")
    return {name: table[:, i] for i, name in enumerate(header)}


def write_json(path: Path, payload: object) -> None:
    """Write JSON with NaN/inf mapped to null (strict JSON for other tools)."""

    def clean(value: object) -> object:
        if isinstance(value, float) and not math.isfinite(value):
            return None
        if isinstance(value, dict):
            return {k: clean(v) for k, v in value.items()}
        if isinstance(value, list | tuple):
            return [clean(v) for v in value]
        return value

    path.write_text(json.dumps(clean(payload), indent=2, sort_keys=False) + "\n")
