"""PNG figures of a run, laid out like the paper's Fig. 10-12 (matplotlib, Agg backend).

Fig. 10 / 11: (a) desired and tracked path, (b) steering angle, (c) longitudinal speed,
(d) longitudinal, (e) lateral, (f) orientation error. Fig. 12: the sliding surfaces s1, s2.
Angles are shown in degrees and errors in centimetres (display only; logs stay SI).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from core.errors import CanloopError

Columns = Mapping[str, np.ndarray]
_DEG = 180.0 / math.pi


def _panels(runs: Mapping[str, Columns], title: str) -> plt.Figure:
    fig, axes = plt.subplots(3, 2, figsize=(11, 11))
    (path, steer), (speed, lon), (lat, head) = axes
    first = next(iter(runs.values()))
    path.plot(first["x_ref"], first["y_ref"], "k--", lw=1.2, label="desired")
    for name, c in runs.items():
        t = c["t"]
        path.plot(c["x_true"], c["y_true"], lw=1.0, label=f"tracked ({name})")
        steer.plot(t, c["steering_cmd"] * _DEG, lw=0.8, label=f"command ({name})")
        steer.plot(t, c["steering_angle"] * _DEG, lw=0.8, alpha=0.7, label=f"actual ({name})")
        speed.plot(t, c["speed_true"], lw=0.9, label=name)
        lon.plot(t, c["longitudinal_error"] * 100.0, lw=0.8, label=name)
        lat.plot(t, c["lateral_error"] * 100.0, lw=0.8, label=name)
        head.plot(t, c["heading_error"] * _DEG, lw=0.8, label=name)
    speed.plot(first["t"], first["speed_ref"], "k--", lw=1.0, label="desired")
    path.set(title="(a) desired and tracked path", xlabel="x [m]", ylabel="y [m]")
    path.set_aspect("equal", adjustable="datalim")
    steer.set(title="(b) steering angle", xlabel="t [s]", ylabel="[deg]")
    speed.set(title="(c) longitudinal speed", xlabel="t [s]", ylabel="[m/s]")
    lon.set(title="(d) longitudinal error", xlabel="t [s]", ylabel="[cm]")
    lat.set(title="(e) lateral error", xlabel="t [s]", ylabel="[cm]")
    head.set(title="(f) orientation error", xlabel="t [s]", ylabel="[deg]")
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def _surfaces(runs: Mapping[str, Columns], title: str) -> plt.Figure:
    fig, (a, b) = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for name, c in runs.items():
        a.plot(c["t"], c["s1"], lw=0.8, label=name)
        b.plot(c["t"], c["s2"], lw=0.8, label=name)
    a.set(title="(a) sliding surface s1 (longitudinal)", ylabel="s1 [m/s]")
    b.set(title="(b) sliding surface s2 (lateral + orientation)", xlabel="t [s]", ylabel="s2")
    for ax in (a, b):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def _has_surfaces(law: str | None, columns: Columns) -> bool:
    """The law has sliding surfaces (registry); an unknown law: its s1/s2 are not all zero."""
    from controllers.registry import LAWS, has_sliding_surfaces

    if law is not None and law in LAWS:
        return has_sliding_surfaces(law)
    return bool(np.any(columns["s1"] != 0.0) or np.any(columns["s2"] != 0.0))


def plot_runs(
    runs: Mapping[str, Columns], out_dir: Path, title: str,
    laws: Mapping[str, str | None] | None = None,
) -> list[Path]:  # fmt: skip
    """Write ``results.png`` (Fig. 10/11 layout) and, if any run's law has sliding surfaces,
    ``sliding_surfaces.png`` (Fig. 12) of those runs only. ``laws`` maps a run's label to its
    law (default: the label is the law's name)."""
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise CanloopError(f"cannot create plot folder {out_dir}: "
                           f"{error.strerror or error}") from None
    written = []
    figures = [("results.png", _panels(runs, title))]
    law_of = laws or {name: name for name in runs}
    with_surfaces = {name: c for name, c in runs.items() if _has_surfaces(law_of.get(name), c)}
    if with_surfaces:
        figures.append(("sliding_surfaces.png", _surfaces(with_surfaces, title)))
    for name, fig in figures:
        path = out_dir / name
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written
