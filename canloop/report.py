"""Write a run folder (signals, metadata, metrics, plots) from a :class:`RunResult`."""

from __future__ import annotations

import platform
import time
from dataclasses import asdict
from pathlib import Path

from canloop import __version__
from canloop.sim import RunResult
from core.errors import CanloopError
from core.metrics import metrics_markdown
from core.runlog import write_json, write_signals
from core.scenario import Scenario


def default_run_dir(scenario: str, law: str, root: Path = Path("runs")) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = root / f"{stamp}-{scenario}-{law}"
    path, i = base, 1
    while path.exists():
        i += 1
        path = base.with_name(f"{base.name}-{i}")
    return path


def reference_meta(scenario: Scenario) -> dict[str, object]:
    """run.json entries of a file reference: its kinematic-consistency check and derivation."""
    report = scenario.reference_consistency()
    if report is None:
        return {}
    return {"reference_consistency": {**asdict(report), "consistent": report.consistent},
            "reference_derive": getattr(scenario.reference, "derive", "file")}  # fmt: skip


def reference_note(scenario: Scenario) -> str | None:
    """A one-line note for stderr when a file reference fails the consistency check."""
    report = scenario.reference_consistency()
    if report is None or report.consistent:
        return None
    derive = getattr(scenario.reference, "derive", "file")
    action = ("v, theta, omega re-derived from x, y (derive = \"xy\")" if derive == "xy"
              else "used as it is (derive = \"xy\" re-derives v, theta, omega from x, y)")
    return f"canloop: note: {scenario.name}: file {report.summary()}; {action}"


def write_run(folder: Path, result: RunResult, plots: bool = True) -> Path:
    """Write everything of ``result`` into ``folder``; returns the folder."""
    if folder.exists() and not folder.is_dir():
        raise CanloopError(f"{folder}: exists and is not a folder (give -o a folder)")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise CanloopError(f"cannot create run folder {folder}: {error.strerror}") from None
    write_signals(folder, result.columns)
    scenario = result.scenario
    if scenario.source_text is not None:
        (folder / "scenario.toml").write_text(scenario.source_text)
    write_json(
        folder / "run.json",
        {
            "canloop_version": __version__,
            "python": platform.python_version(),
            "scenario": scenario.name,
            "scenario_file": str(scenario.source) if scenario.source else None,
            "law": result.law,
            "gains": result.gains,
            "controller_options": result.options,
            "plant_parameters": result.plant_parameters,
            "quantized": result.quantized,
            "completed": result.completed,
            **reference_meta(scenario),
            **result.meta,
        },
    )
    write_json(folder / "metrics.json", result.metrics.as_dict())
    status = "" if result.completed else " (INTERRUPTED: partial run)"
    title = f"{scenario.name}, {result.law}{status}"
    (folder / "metrics.md").write_text(metrics_markdown({result.law: result.metrics}, title))
    if plots:
        from canloop.plots import plot_runs  # matplotlib: imported only when plotting

        plot_runs({result.law: result.columns}, folder / "plots", title)
    return folder
