"""The published numbers, pinned: every per-scenario row of docs/results.json (the numbers of
docs/results.md and the README's claims section, written together by scripts/reproduce-results)
is recomputed from the RunSpec stored beside it and must agree within a relative 1e-6 (the
runs are deterministic: any drift is a change of behaviour). A failure lists every drifted
number by scenario, law, seed, steering-rate limit and metric.

To change the numbers on purpose: rerun ``scripts/reproduce-results`` (it rewrites the README
section, docs/results.md and docs/results.json) and commit the three together.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from data_support import missing_data

from canloop.evaluate import RunSpec, evaluate
from core.scenario import FileReference

ROOT = Path(__file__).resolve().parents[1]
RELATIVE = 1e-6
ABSOLUTE = 1e-12


def published_rows() -> list[dict]:
    return json.loads((ROOT / "docs" / "results.json").read_text())["rows"]


def _needs_shared_data(scenario: str) -> bool:
    from canloop.scenarios import load_scenario

    loaded = load_scenario(scenario)
    return isinstance(loaded.reference, FileReference) and not loaded.reference.available()


SCENARIOS = sorted({row["scenario"] for row in published_rows()})


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_published_numbers_recompute(scenario: str) -> None:
    if _needs_shared_data(scenario):
        missing_data(f"{scenario}: its reference file")
    drift = []
    rows = [row for row in published_rows() if row["scenario"] == scenario]
    assert rows, scenario
    for row in rows:
        evaluation = evaluate(RunSpec(**row["run_spec"]))
        where = (f"{row['scenario']} / {row['label']} / seed {row['seed']} / "
                 f"steering_rate_max {row['steering_rate_max']}")  # fmt: skip
        if evaluation.status != "ok":
            drift.append(f"{where}: run {evaluation.status}: {evaluation.error}")
            continue
        for metric, published in row["metrics"].items():
            got = evaluation.metrics[metric]
            if published is None:
                if not math.isnan(got):
                    drift.append(f"{where}: {metric}: published n/a, now {got!r}")
            elif not math.isclose(got, published, rel_tol=RELATIVE, abs_tol=ABSOLUTE):
                drift.append(f"{where}: {metric}: published {published!r}, now {got!r} "
                             f"({(got - published) / published if published else math.inf:+.2%})")
    assert not drift, "published numbers drifted (rerun scripts/reproduce-results on " \
        "purpose):\n" + "\n".join(drift)


def test_every_named_scenario_row_has_its_run_spec() -> None:
    rows = published_rows()
    assert len(rows) >= 8 * 2
    for row in rows:
        spec = RunSpec(**row["run_spec"])
        assert spec.scenario == row["scenario"]
        assert set(row["metrics"]) >= {"max_lateral_error", "rms_lateral_error",
                                       "max_longitudinal_error", "chattering_index"}
