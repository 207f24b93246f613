"""Write a run folder (signals, metadata, metrics, plots) from a :class:`RunResult`."""

from __future__ import annotations

import platform
import time
from collections.abc import Mapping
from dataclasses import asdict
from pathlib import Path

from canloop import __version__
from canloop.sim import RunResult
from core.errors import CanloopError
from core.interrupts import shielded
from core.metrics import metrics_markdown
from core.runlog import write_json, write_signals, write_text_atomic
from core.scenario import Scenario


def default_run_dir(scenario: str, law: str, root: Path = Path("runs")) -> Path:
    """``runs/<stamp>-<scenario>-<law>[-N]``, created here (``mkdir`` claims the name, so two
    runs started in the same second, even in two processes, never share a folder)."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    base = root / f"{stamp}-{scenario}-{law}"
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise CanloopError(f"cannot create {root}: {error.strerror}") from None
    for i in range(1, 10_000):
        path = base if i == 1 else base.with_name(f"{base.name}-{i}")
        try:
            path.mkdir()
        except FileExistsError:
            continue
        except OSError as error:
            raise CanloopError(f"cannot create run folder {path}: {error.strerror}") from None
        return path
    raise CanloopError(f"{root}: no free run folder name for {base.name}")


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


def rows_of(result: RunResult) -> int:
    return len(next(iter(result.columns.values()))) if result.columns else 0


def run_info(result: RunResult) -> dict[str, object]:
    """The run.json of ``result`` (provenance included)."""
    from canloop.provenance import provenance

    scenario = result.scenario
    rows = rows_of(result)
    return {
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
        "samples_recorded": rows,
        **reference_meta(scenario),
        **result.meta,
        "provenance": provenance(scenario),
    }


def write_run(
    folder: Path,
    result: RunResult,
    plots: bool = True,
    extra: Mapping[str, object] | None = None,
) -> Path:
    """Write everything of ``result`` into ``folder``; returns the folder.

    ``extra`` maps further JSON files (e.g. ``bench.json``) to their content. Signals cannot
    cut the writing short (``core.interrupts.shielded``); each file is written atomically and
    run.json last, so a folder with run.json is complete.
    """
    if folder.exists() and not folder.is_dir():
        raise CanloopError(f"{folder}: exists and is not a folder (give -o a folder)")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise CanloopError(f"cannot create run folder {folder}: {error.strerror}") from None
    with shielded():
        write_signals(folder, result.columns)
        scenario = result.scenario
        if scenario.source_text is not None:
            write_text_atomic(folder / "scenario.toml", scenario.source_text)
        write_json(folder / "metrics.json", result.metrics.as_dict())
        title = run_title(scenario.name, result.law, result.completed, result.quantized,
                          faulted=result.meta.get("status") == "faulted")  # fmt: skip
        write_text_atomic(folder / "metrics.md",
                          metrics_markdown({result.law: result.metrics}, title))
        for name, payload in (extra or {}).items():
            write_json(folder / name, payload)
        info = run_info(result)
        if plots and rows_of(result):
            from canloop.plots import plot_runs  # matplotlib: imported only when plotting

            plot_runs({result.law: result.columns}, folder / "plots", title)
        from canloop.html_report import write_html_report

        write_html_report(folder, info, result.metrics.as_dict(), extra or {})
        write_json(folder / "run.json", info)
    return folder


def run_title(scenario: str, law: str, completed: bool, quantized: bool | None = None,
              faulted: bool = False) -> str:  # fmt: skip
    """'paper, lyapunov (CAN-quantized)' -- with '(INTERRUPTED: partial run)' when cut short,
    '(FAULTED: ...)' when a fault (safe stop, lost controller) ended it."""
    kind = {True: " (CAN-quantized)", False: " (unquantized sim)", None: ""}[quantized]
    status = ("" if completed else " (FAULTED: see end_reasons in run.json)" if faulted
              else " (INTERRUPTED: partial run)")  # fmt: skip
    return f"{scenario}, {law}{kind}{status}"
