"""Metrics of core.metrics on signals whose figures are known in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from core.metrics import (
    ConvergenceBand,
    chattering_index,
    compute_metrics,
    metrics_markdown,
    time_to_converge,
)

TS = 0.1


def _columns(n: int = 1000) -> dict[str, np.ndarray]:
    t = np.arange(n) * TS
    return {
        "t": t,
        "lateral_error": 0.03 * np.sin(2 * np.pi * 0.05 * t),
        "longitudinal_error": np.full(n, -0.02),
        "heading_error": np.zeros(n),
        "steering_cmd": 0.1 * np.sin(2 * np.pi * 0.05 * t),
    }


def test_error_figures_match_closed_form() -> None:
    m = compute_metrics(_columns(), TS)
    # A sine of amplitude A sampled over whole periods: max ~ A, RMS = A / sqrt(2).
    assert m.max_lateral_error == pytest.approx(0.03, rel=1e-3)
    assert m.rms_lateral_error == pytest.approx(0.03 / math.sqrt(2), rel=1e-3)
    assert m.max_longitudinal_error == pytest.approx(0.02)
    assert m.rms_longitudinal_error == pytest.approx(0.02)
    # RMS of the rate of A sin(w t) is A w / sqrt(2) (finite differences: within 0.1 %).
    w = 2 * np.pi * 0.05
    assert m.rms_steering_rate == pytest.approx(0.1 * w / math.sqrt(2), rel=1e-3)
    # Total variation of 5 periods of amplitude A is 5 * 4A, less the one interval the
    # samples 0 .. 99.9 s do not cover (A sin(w Ts)); peaks fall on samples exactly.
    expected = 5 * 4 * 0.1 - 0.1 * math.sin(w * TS)
    assert m.steering_total_variation == pytest.approx(expected, rel=1e-9)


def test_chattering_index_separates_smooth_from_bang_bang() -> None:
    t = np.arange(2000) * TS
    smooth = 0.2 * np.sin(2 * np.pi * 0.05 * t)
    bang_bang = 0.4 * np.sign(np.sin(2 * np.pi * 2.5 * t + 0.3))
    assert chattering_index(smooth, TS) < 1e-3
    assert chattering_index(bang_bang, TS) > 0.9
    assert chattering_index(np.zeros(100), TS) == 0.0


def test_time_to_converge_is_last_entry_into_the_band() -> None:
    t = np.arange(100) * TS
    lateral = np.where(t < 3.0, 0.5, 0.01)
    lateral[50] = 0.2  # a late excursion at t = 5.0 s moves the convergence time to 5.1 s
    zeros = np.zeros_like(t)
    assert time_to_converge(t, lateral, zeros, zeros) == pytest.approx(5.1)
    assert math.isnan(time_to_converge(t, np.full_like(t, 1.0), zeros, zeros))
    assert time_to_converge(t, zeros, zeros, zeros, ConvergenceBand()) == 0.0
    # Longitudinal errors count only when a band is given for them.
    big = np.full_like(t, 1.0)
    assert time_to_converge(t, zeros, zeros, big) == 0.0
    assert math.isnan(time_to_converge(t, zeros, zeros, big, ConvergenceBand(longitudinal=0.1)))


def test_markdown_table_has_one_column_per_run() -> None:
    m = compute_metrics(_columns(), TS)
    table = metrics_markdown({"lyapunov": m, "smc": m}, "demo")
    assert "| metric | unit | lyapunov | smc |" in table
    assert "| max abs lateral error | cm | 3.000 | 3.000 |" in table
