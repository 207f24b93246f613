"""Edges of core.metrics that the closed-form tests do not pin: the exact table formats, the
chattering index's weighting and bins, convergence at the band's edge, the run's duration.
Written against surviving mutants (docs/testing.md)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from core.metrics import (
    DISPLAY,
    ConvergenceBand,
    RunMetrics,
    chattering_index,
    compute_metrics,
    format_value,
    metrics_markdown,
    metrics_text,
    time_to_converge,
)

TS = 0.1
N = 2000  # 200 s: 0.005 Hz bins


def tone(frequency: float, amplitude: float = 1.0) -> np.ndarray:
    return amplitude * np.sin(2.0 * math.pi * frequency * np.arange(N) * TS)


def metrics(**values: float) -> RunMetrics:
    base = {field.name: 0.0 for field in dataclasses.fields(RunMetrics)}
    base.update(samples=10, duration=1.0)
    base.update(values)
    return RunMetrics(**base)  # type: ignore[arg-type]


# --- chattering index ---------------------------------------------------------------------


def test_chattering_index_weights_power_not_amplitude() -> None:
    """Amplitudes 1 (0.5 Hz) and 2 (2 Hz): power share above 1 Hz is 4 / (1 + 4)."""
    assert chattering_index(tone(0.5) + tone(2.0, 2.0), TS) == pytest.approx(0.8, abs=1e-9)


def test_chattering_index_counts_the_lowest_bin_and_excludes_the_cutoff_bin() -> None:
    lowest = 1.0 / (N * TS)  # bin 1
    assert chattering_index(tone(lowest) + tone(2.0), TS) == pytest.approx(0.5, abs=1e-9)
    assert chattering_index(tone(1.0), TS) == pytest.approx(0.0, abs=1e-9)  # "above 1 Hz"
    assert chattering_index(tone(1.005), TS) == pytest.approx(1.0, abs=1e-9)


def test_chattering_index_needs_four_samples() -> None:
    assert math.isnan(chattering_index(np.array([0.0, 1.0, 0.0]), TS))
    assert math.isfinite(chattering_index(np.array([0.0, 1.0, 0.0, 1.0]), TS))


def test_chattering_index_ignores_the_mean() -> None:
    signal = tone(0.5) + tone(2.0)
    assert chattering_index(signal + 5.0, TS) == pytest.approx(chattering_index(signal, TS))


# --- convergence --------------------------------------------------------------------------


def test_the_band_edge_is_inside() -> None:
    t = np.arange(10) * TS
    band = ConvergenceBand(lateral=0.05, heading=0.01, longitudinal=0.2)
    at_edge = time_to_converge(t, np.full(10, 0.05), np.full(10, -0.01), np.full(10, 0.2), band)
    assert at_edge == 0.0


def test_a_single_sample_run_converges_when_inside() -> None:
    t = np.array([0.0])
    assert time_to_converge(t, np.zeros(1), np.zeros(1), np.zeros(1)) == 0.0
    assert math.isnan(time_to_converge(np.array([]), np.array([]), np.array([]), np.array([])))


def test_entering_the_band_at_the_last_sample_converges_there() -> None:
    t = np.arange(5) * TS
    lateral = np.array([1.0, 1.0, 1.0, 1.0, 0.0])
    zeros = np.zeros(5)
    assert time_to_converge(t, lateral, zeros, zeros) == pytest.approx(0.4)


# --- compute_metrics ----------------------------------------------------------------------


def columns(n: int, t0: float = 0.0) -> dict[str, np.ndarray]:
    t = t0 + np.arange(n) * TS
    steering = tone(2.0)[:n] * 0.1 + tone(0.5)[:n] * 0.1
    return {"t": t, "lateral_error": np.full(n, 0.04), "longitudinal_error": np.zeros(n),
            "heading_error": np.zeros(n), "steering_cmd": steering}  # fmt: skip


def test_samples_and_duration() -> None:
    result = compute_metrics(columns(50, t0=3.0), TS)
    assert result.samples == 50
    assert result.duration == pytest.approx(50 * TS)
    empty = compute_metrics({k: v[:0] for k, v in columns(5).items()}, TS)
    assert empty.samples == 0 and empty.duration == 0.0
    assert math.isnan(empty.max_lateral_error) and math.isnan(empty.rms_lateral_error)


def test_compute_metrics_passes_ts_cutoff_and_band_through() -> None:
    cols = columns(N)
    steering = cols["steering_cmd"]
    assert compute_metrics(cols, TS).chattering_index == pytest.approx(
        chattering_index(steering, TS)
    )
    assert compute_metrics(cols, TS).chattering_index == pytest.approx(0.5, abs=1e-6)
    assert compute_metrics(cols, TS, chatter_cutoff_hz=3.0).chattering_index == pytest.approx(
        0.0, abs=1e-6
    )
    assert compute_metrics(cols, TS).time_to_converge == 0.0  # 4 cm inside the 5 cm default
    tight = ConvergenceBand(lateral=0.03)
    assert math.isnan(compute_metrics(cols, TS, band=tight).time_to_converge)


def test_as_dict_holds_every_field() -> None:
    m = metrics(max_lateral_error=0.5)
    assert m.as_dict() == {f.name: getattr(m, f.name) for f in dataclasses.fields(RunMetrics)}


# --- tables -------------------------------------------------------------------------------


def test_format_value_scales_and_marks_missing_values() -> None:
    assert format_value("max_lateral_error", 0.0123) == "1.230"  # cm
    assert format_value("max_heading_error", math.pi) == "180.000"  # deg
    assert format_value("max_lateral_error", math.nan) == "n/a"
    assert format_value("time_to_converge", math.inf) == "n/a"


def test_markdown_table_exact_layout() -> None:
    table = metrics_markdown({"a": metrics(max_lateral_error=0.01)}, "title")
    lines = table.split("\n")
    assert lines[:4] == ["### title", "", "| metric | unit | a |", "|---|---|---|"]
    assert lines[4] == "| max abs lateral error | cm | 1.000 |"
    assert table.endswith(" |\n") and lines[-1] == ""
    assert len(lines) == 4 + len(DISPLAY) + 1
    untitled = metrics_markdown({"a": metrics(), "b": metrics()})
    assert untitled.split("\n")[:2] == ["| metric | unit | a | b |", "|---|---|---|---|"]


def test_text_table_exact_layout() -> None:
    text = metrics_text({"lyapunov": metrics(max_lateral_error=0.01), "smc": metrics()})
    lines = text.split("\n")
    width = max(len(label) for label, _, _ in DISPLAY.values()) + 8
    assert lines[0] == "metric".ljust(width) + "lyapunov".rjust(14) + "smc".rjust(14)
    assert lines[1] == "max abs lateral error [cm]".ljust(width) + "1.000".rjust(14) + (
        "0.000".rjust(14)
    )
    index = list(DISPLAY).index("chattering_index") + 1
    assert lines[index].startswith("chattering index (>1 Hz power share) ")
    assert "[]" not in text  # a unitless figure gets no brackets
    assert len(lines) == 1 + len(DISPLAY) + 1 and lines[-1] == ""
