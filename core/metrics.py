"""Tracking and smoothness figures of a run (the numbers the paper's Section IV discusses).

All figures are computed from the logged columns (see :mod:`core.runlog`), on the TRUE
pose, so sensor noise does not flatter or penalise a controller.

- max / RMS of the longitudinal, lateral and heading errors (reference frame, eq. 3 with
  theta_e = theta_r - theta_d);
- steering smoothness of the commanded angle phi_c: RMS rate (Delta phi / Ts), total variation
  (sum |Delta phi|) and a chattering index = share of the mean-removed signal's power above
  ``chatter_cutoff_hz`` (1 Hz by default; Nyquist is 5 Hz at Ts = 0.1 s), so a bang-bang
  steering scores near 1 and a smooth one near 0;
- time to converge: the first time after which |lateral| <= 5 cm and |heading| <= 2 deg hold
  for the rest of the run (NaN if never). Path errors only: the longitudinal error of a law
  without acceleration feed-forward (Lyapunov, eq. 8) follows every speed change of the
  reference and is reported by its max/RMS instead.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class ConvergenceBand:
    """|lateral| [m] and |heading| [rad] bounds; ``longitudinal`` [m] is off (inf) by default."""

    lateral: float = 0.05
    heading: float = math.radians(2.0)
    longitudinal: float = math.inf


@dataclass(frozen=True, slots=True)
class RunMetrics:
    samples: int
    duration: float
    max_lateral_error: float
    rms_lateral_error: float
    max_longitudinal_error: float
    rms_longitudinal_error: float
    max_heading_error: float
    rms_heading_error: float
    rms_steering_rate: float
    steering_total_variation: float
    chattering_index: float
    time_to_converge: float
    max_steering: float

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


#: Units and labels for reports: field -> (label, unit, scale to the display unit).
DISPLAY: dict[str, tuple[str, str, float]] = {
    "max_lateral_error": ("max abs lateral error", "cm", 100.0),
    "rms_lateral_error": ("RMS lateral error", "cm", 100.0),
    "max_longitudinal_error": ("max abs longitudinal error", "cm", 100.0),
    "rms_longitudinal_error": ("RMS longitudinal error", "cm", 100.0),
    "max_heading_error": ("max abs heading error", "deg", 180.0 / math.pi),
    "rms_heading_error": ("RMS heading error", "deg", 180.0 / math.pi),
    "rms_steering_rate": ("RMS steering rate", "deg/s", 180.0 / math.pi),
    "steering_total_variation": ("steering total variation", "deg", 180.0 / math.pi),
    "chattering_index": ("chattering index (>1 Hz power share)", "", 1.0),
    "time_to_converge": ("time to converge", "s", 1.0),
    "max_steering": ("max abs steering command", "deg", 180.0 / math.pi),
}


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(values)))) if values.size else math.nan


def _max_abs(values: np.ndarray) -> float:
    return float(np.max(np.abs(values))) if values.size else math.nan


def chattering_index(signal: np.ndarray, ts: float, cutoff_hz: float = 1.0) -> float:
    """Share of the power of ``signal - mean`` above ``cutoff_hz`` (0 = smooth, 1 = all HF)."""
    if signal.size < 4:
        return math.nan
    centred = signal - np.mean(signal)
    power = np.abs(np.fft.rfft(centred)) ** 2
    freqs = np.fft.rfftfreq(signal.size, d=ts)
    total = float(np.sum(power[1:]))
    if total == 0.0:
        return 0.0
    return float(np.sum(power[freqs > cutoff_hz]) / total)


def time_to_converge(
    t: np.ndarray,
    lateral: np.ndarray,
    heading: np.ndarray,
    longitudinal: np.ndarray,
    band: ConvergenceBand = ConvergenceBand(),
) -> float:
    """First time after which all three errors stay inside ``band`` until the end."""
    inside = (
        (np.abs(lateral) <= band.lateral)
        & (np.abs(heading) <= band.heading)
        & (np.abs(longitudinal) <= band.longitudinal)
    )
    if inside.size == 0 or not inside[-1]:
        return math.nan
    outside = np.flatnonzero(~inside)
    return float(t[0] if outside.size == 0 else t[outside[-1] + 1])


def compute_metrics(
    columns: Mapping[str, np.ndarray],
    ts: float,
    chatter_cutoff_hz: float = 1.0,
    band: ConvergenceBand = ConvergenceBand(),
) -> RunMetrics:
    """Figures of one run from its logged columns."""
    t = columns["t"]
    lateral = columns["lateral_error"]
    longitudinal = columns["longitudinal_error"]
    heading = columns["heading_error"]
    steering = columns["steering_cmd"]
    rate = np.diff(steering) / ts
    return RunMetrics(
        samples=int(t.size),
        duration=float(t[-1] - t[0] + ts) if t.size else 0.0,
        max_lateral_error=_max_abs(lateral),
        rms_lateral_error=_rms(lateral),
        max_longitudinal_error=_max_abs(longitudinal),
        rms_longitudinal_error=_rms(longitudinal),
        max_heading_error=_max_abs(heading),
        rms_heading_error=_rms(heading),
        rms_steering_rate=_rms(rate),
        steering_total_variation=float(np.sum(np.abs(np.diff(steering)))),
        chattering_index=chattering_index(steering, ts, chatter_cutoff_hz),
        time_to_converge=time_to_converge(t, lateral, heading, longitudinal, band),
        max_steering=_max_abs(steering),
    )


def format_value(field: str, value: float) -> str:
    _, _, scale = DISPLAY[field]
    return "n/a" if not math.isfinite(value) else f"{value * scale:.3f}"


def metrics_markdown(rows: Mapping[str, RunMetrics], title: str = "") -> str:
    """A Markdown table, one column per run (e.g. per law)."""
    names = list(rows)
    lines = [f"### {title}", ""] if title else []
    lines.append("| metric | unit | " + " | ".join(names) + " |")
    lines.append("|---|---|" + "---|" * len(names))
    for field, (label, unit, _) in DISPLAY.items():
        values = [format_value(field, getattr(rows[n], field)) for n in names]
        lines.append(f"| {label} | {unit} | " + " | ".join(values) + " |")
    return "\n".join(lines) + "\n"


def metrics_text(rows: Mapping[str, RunMetrics]) -> str:
    """A fixed-width terminal table, one column per run."""
    names = list(rows)
    width = max(len(label) for label, _, _ in DISPLAY.values()) + 8
    out = [f"{'metric':<{width}}" + "".join(f"{n:>14}" for n in names)]
    for field, (label, unit, _) in DISPLAY.items():
        head = f"{label} [{unit}]" if unit else label
        out.append(
            f"{head:<{width}}"
            + "".join(f"{format_value(field, getattr(rows[n], field)):>14}" for n in names)
        )
    return "\n".join(out) + "\n"
