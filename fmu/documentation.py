"""The FMU's own documentation (``documentation/index.html``, as Reference-FMUs ship it) and
its licence files, generated from the one variable table so that the units, ranges and start
values in the HTML are the modelDescription's."""

from __future__ import annotations

import math
from html import escape

from fmu import model_description
from fmu.variables import VARIABLES, VEHICLE_MODELS, Variable, value_reference

MIT_LICENSE = """MIT License

Copyright (c) canloop contributors

Permission is hereby granted, free of charge, to any person obtaining a copy of this software
and associated documentation files (the "Software"), to deal in the Software without
restriction, including without limitation the rights to use, copy, modify, merge, publish,
distribute, sublicense, and/or sell copies of the Software, and to permit persons to whom the
Software is furnished to do so, subject to the following conditions:

The above copyright notice and this permission notice shall be included in all copies or
substantial portions of the Software.

THE SOFTWARE IS PROVIDED "AS IS", WITHOUT WARRANTY OF ANY KIND, EXPRESS OR IMPLIED, INCLUDING
BUT NOT LIMITED TO THE WARRANTIES OF MERCHANTABILITY, FITNESS FOR A PARTICULAR PURPOSE AND
NONINFRINGEMENT. IN NO EVENT SHALL THE AUTHORS OR COPYRIGHT HOLDERS BE LIABLE FOR ANY CLAIM,
DAMAGES OR OTHER LIABILITY, WHETHER IN AN ACTION OF CONTRACT, TORT OR OTHERWISE, ARISING FROM,
OUT OF OR IN CONNECTION WITH THE SOFTWARE OR THE USE OR OTHER DEALINGS IN THE SOFTWARE.
"""

FMI_HEADERS_NOTICE = """The FMI headers in sources/ (fmi2*.h, fmi3*.h) are published by the
Modelica Association Project "FMI" under the 2-Clause BSD License; see the notice at the top
of each header.
"""

EQUATIONS = """Kinematic bicycle (vehicle_model = kinematic, Alcala et al. eq. 1, standard axes,
reference point the rear-axle centre):
    x' = v cos(yaw),   y' = v sin(yaw),   yaw' = v tan(delta) / l

Dynamic single-track with linear tyres (vehicle_model = dynamic), states vy (CoG lateral
velocity) and r (yaw rate):
    alpha_f = delta - (vy + a r) / v,   alpha_r = -(vy - b r) / v
    vy' = (Cf alpha_f + Cr alpha_r) / m - v r,   r' = (a Cf alpha_f - b Cr alpha_r) / Iz
blended with the kinematic model by lambda(v) = clip((v - v_low) / (v_high - v_low), 0, 1):
    yaw' = lambda r + (1 - lambda) v tan(delta) / l,  rear-axle lateral velocity lambda (vy - b r)
with the tyre model evaluated at max(v, v_low).

Actuators (solved exactly for a command u held over the step):
    delta' = clip((clip(u_delta, +-delta_max) - delta) / tau_delta, +-delta_rate_max)
    v'     = clip((clip(u_v, v_min, v_max) - v) / tau_v, -decel_max, accel_max)
tau = 0 means no lag (the state moves at the rate limit).

Integration: RK4 on (x, y, yaw, vy, r) at the fixed integration_step; a communication step
that is not a multiple of it ends with one shorter sub-step."""

NOISE = """Sensor noise: x, y, yaw, speed, yaw_rate = true value + sigma N(0, 1), one sample
per output per communication point, held. Process noise: after each internal sub-step of h
seconds, x, y, yaw and speed get sigma sqrt(h / 1 s) N(0, 1) (sigma: the std of the random walk
after 1 s), speed is clipped to [speed_min, speed_max] again. The generator is counter-based:
every N(0, 1) sample is addressed by (seed, k, channel), k = the number of sub-steps taken so
far, so the same seed gives the same trajectory for any communication step that is a whole
number of integration steps. The bits of a sample come from a splitmix64 stream started at a
hash of the three, turned into N(0, 1) by a 256-layer Ziggurat. noise_enabled = false gives
measured outputs equal to the true ones."""


def _number(variable: Variable, value: float | int | bool | None) -> str:
    if value is None:
        return ""
    if variable.kind == "Boolean":
        return "true" if value else "false"
    if variable.kind != "Real":
        return str(int(value))
    value = float(value)
    if value == math.nextafter(0.0, 1.0):
        return "&gt; 0 (declared 5e-324)"
    return escape(repr(value))


def _variable_rows() -> list[str]:
    rows = []
    for variable in VARIABLES:
        kind = "Enumeration (VehicleModel)" if variable.kind == "Enumeration" else variable.kind
        rows.append(
            "<tr>"
            + "".join(
                f"<td>{cell}</td>"
                for cell in (
                    f"<code>{variable.name}</code>",
                    value_reference(variable.name),
                    variable.causality,
                    kind,
                    escape(variable.unit),
                    _number(variable, variable.start),
                    _number(variable, variable.min),
                    _number(variable, variable.max),
                    escape(variable.description),
                )
            )
            + "</tr>"
        )
    return rows


def index_html(fmi_version: int) -> str:
    """``documentation/index.html`` of the FMI ``fmi_version`` FMU."""
    items = "".join(
        f"<li><code>{value}</code> {escape(name)}: {escape(text)}</li>"
        for name, value, text in VEHICLE_MODELS
    )
    rows = "\n".join(_variable_rows())
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>{model_description.MODEL_IDENTIFIER}</title>
<style>
body {{ font-family: sans-serif; max-width: 70em; margin: 2em auto; }}
table {{ border-collapse: collapse; }} td, th {{ border: 1px solid #bbb; padding: 2px 6px; }}
</style>
</head>
<body>
<h1>{model_description.MODEL_IDENTIFIER} (FMI {fmi_version}.0 co-simulation)</h1>
<p>{escape(model_description.MODEL_DESCRIPTION)}.</p>
<p>Version {escape(model_description.package_version())}, {escape(model_description.AUTHOR)}.
Token <code>{model_description.instantiation_token(fmi_version)}</code>.</p>

<h2>Model equations</h2>
<pre>{escape(EQUATIONS)}</pre>
<p><code>vehicle_model</code> is an enumeration:</p>
<ul>{items}</ul>

<h2>Noise model</h2>
<p>{escape(NOISE)}</p>

<h2>Variables</h2>
<p>Angles are in rad (display unit deg). Declared min/max are what the FMU enforces when it
enters initialization: a bound written "&gt; 0" is exclusive and declared as the smallest
positive double; a bound just below pi/2 (1.5707963267948963) is the exclusive limit
steering_max &lt; pi/2. Relations between parameters (speed_min &le; speed0 &le; speed_max,
|steering0| &le; steering_max, cog_to_front + cog_to_rear = wheelbase, blend_speed_low &le;
blend_speed_high) are checked too. Every parameter is checked whichever model is chosen.
Inputs outside the limits are clipped (steering to &plusmn;steering_max, speed to [speed_min,
speed_max]), not rejected.</p>
<table>
<tr><th>name</th><th>vr</th><th>causality</th><th>type</th><th>unit</th><th>start</th>
<th>min</th><th>max</th><th>description</th></tr>
{rows}
</table>

<h2>Platforms</h2>
<p>Binaries for x86_64-linux (glibc 2.17 or newer), aarch64-linux, x86_64-windows and
x86_64/aarch64-darwin (FMI 2.0: linux64, win64 and a universal darwin64), cross-compiled with
Zig. The sources in <code>sources/</code> build with any C99 compiler
(<code>cc -shared sources/*.c -lm</code>; FMI 3.0: see buildDescription.xml).</p>

<h2>License</h2>
<p>{escape(model_description.LICENSE)}.
See <a href="licenses/LICENSE.txt">licenses/LICENSE.txt</a>.</p>
</body>
</html>
"""
