"""``report.html`` of a run folder: metrics, the plots, bench figures and provenance in one
self-contained page (inline CSS; the PNGs are linked from ``plots/``)."""

from __future__ import annotations

import html
import json
from collections.abc import Mapping
from pathlib import Path

from core.metrics import DISPLAY
from core.runlog import write_text_atomic

_STYLE = """body{font-family:sans-serif;margin:2em;max-width:70em}table{border-collapse:collapse;
margin:1em 0}td,th{border:1px solid #bbb;padding:.25em .6em;text-align:left}
th{background:#eee}.num{text-align:right;font-family:monospace}.warn{color:#a00;font-weight:bold}
img{max-width:100%;border:1px solid #ddd;margin:.5em 0}code{background:#f4f4f4}"""


def _rows(pairs: Mapping[str, object]) -> str:
    return "".join(f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(_text(v))}</td></tr>"
                   for k, v in pairs.items())  # fmt: skip


def _text(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, dict | list):
        return json.dumps(value)
    return "" if value is None else str(value)


def metrics_rows(metrics: Mapping[str, object]) -> str:
    out = []
    for name, (label, unit, scale) in DISPLAY.items():
        value = metrics.get(name)
        shown = f"{value * scale:.3f}" if isinstance(value, int | float) else "n/a"
        out.append(f"<tr><td>{html.escape(label)}</td><td>{html.escape(unit)}</td>"
                   f'<td class="num" data-metric="{name}">{shown}</td></tr>')  # fmt: skip
    return "".join(out)


def render(folder: Path, info: Mapping[str, object], metrics: Mapping[str, object],
           extra: Mapping[str, object]) -> str:  # fmt: skip
    """The page (see the module docstring)."""
    title = f"{info.get('scenario')}, {info.get('law')}"
    kind = "CAN-quantized run" if info.get("quantized") else "unquantized sim"
    status = ("complete" if info.get("completed") else
              f"INTERRUPTED: partial run, {info.get('samples_recorded')} of "
              f"{info.get('samples_planned')} samples")  # fmt: skip
    plots = sorted((folder / "plots").glob("*.png")) if (folder / "plots").is_dir() else []
    figures = "".join(f'<figure><img src="plots/{html.escape(p.name)}" alt="{p.stem}">'
                      f"<figcaption>{html.escape(p.name)}</figcaption></figure>"
                      for p in plots) or "<p>no plots (run with plots to get them)</p>"
    run = {k: info.get(k) for k in ("scenario", "scenario_file", "law", "gains",
                                    "controller_options", "ts", "samples_planned",
                                    "samples_recorded", "transport", "mode", "fmi_version")
           if k in info}  # fmt: skip
    bench = extra.get("bench.json")
    bench_html = ""
    if isinstance(bench, Mapping):
        flat = {k: v for k, v in bench.items() if k != "timing"}
        timing = bench.get("timing") or {}
        bench_html = (f"<h2>Bus</h2><table>{_rows(flat)}</table>"
                      + (f"<table>{_rows(timing)}</table>" if timing else ""))  # type: ignore[arg-type]
    provenance = info.get("provenance") or {}
    status_class = "" if info.get("completed") else ' class="warn"'
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>canloop run: {html.escape(title)}</title>
<style>{_STYLE}</style></head>
<body data-completed="{str(bool(info.get('completed'))).lower()}">
<h1>canloop run: {html.escape(title)}</h1>
<p>{html.escape(kind)}; <span id="status"{status_class}>{html.escape(status)}</span></p>
<h2>Metrics</h2>
<table id="metrics"><tr><th>metric</th><th>unit</th><th>value</th></tr>
{metrics_rows(metrics)}</table>
<h2>Plots</h2>{figures}
<h2>Run</h2><table>{_rows(run)}</table>
{bench_html}
<h2>Provenance</h2><table id="provenance">{_rows(provenance)}</table>
<h2>Plant parameters</h2><table>{_rows(info.get("plant_parameters") or {})}</table>
<script>
// for headless checks: how many plots the browser could actually decode
window.addEventListener("load", () => {{
  const ok = [...document.images].filter(i => i.complete && i.naturalWidth > 0).length;
  document.body.setAttribute("data-images-loaded", String(ok));
}});
</script>
</body></html>
"""


def write_html_report(folder: Path, info: Mapping[str, object], metrics: Mapping[str, object],
                      extra: Mapping[str, object]) -> Path:  # fmt: skip
    path = folder / "report.html"
    write_text_atomic(path, render(folder, info, metrics, extra))
    return path
