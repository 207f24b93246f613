"""The plant's variables: the one table that the modelDescription.xml of both FMI versions and
the C value-reference header are generated from, so names, value references, units and start
values can never drift apart.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

Causality = Literal["parameter", "input", "output"]
Kind = Literal["Real", "Integer", "Boolean"]


@dataclass(frozen=True, slots=True)
class Variable:
    name: str
    kind: Kind
    causality: Causality
    start: float | int | bool | None
    unit: str
    description: str
    min: float | None = None
    max: float | None = None


_DEG = math.pi / 180.0

#: Order defines the value references (1-based, per the table below; 0 is ``time``).
VARIABLES: tuple[Variable, ...] = (
    # --- inputs (continuous, sampled at each communication point) ---
    Variable("steering_cmd", "Real", "input", 0.0, "rad", "Commanded front steering angle"),
    Variable("speed_cmd", "Real", "input", 0.0, "m/s", "Commanded longitudinal speed"),
    # --- measured outputs (with seeded sensor noise) ---
    Variable("x", "Real", "output", None, "m", "Measured x of the rear-axle centre"),
    Variable("y", "Real", "output", None, "m", "Measured y of the rear-axle centre"),
    Variable("yaw", "Real", "output", None, "rad", "Measured yaw, wrapped to [-pi, pi)"),
    Variable("speed", "Real", "output", None, "m/s", "Measured longitudinal speed"),
    Variable("yaw_rate", "Real", "output", None, "rad/s", "Measured yaw rate"),
    # --- noise-free outputs for evaluation ---
    Variable("x_true", "Real", "output", None, "m", "True x of the rear-axle centre"),
    Variable("y_true", "Real", "output", None, "m", "True y of the rear-axle centre"),
    Variable("yaw_true", "Real", "output", None, "rad", "True yaw, wrapped to [-pi, pi)"),
    Variable("speed_true", "Real", "output", None, "m/s", "True longitudinal speed"),
    Variable("yaw_rate_true", "Real", "output", None, "rad/s", "True yaw rate"),
    Variable("steering_angle", "Real", "output", None, "rad", "Actual front steering angle"),
    Variable("lateral_velocity", "Real", "output", None, "m/s",
             "Lateral velocity at the rear axle (0 for the kinematic model)"),
    Variable("accel", "Real", "output", None, "m/s2", "Actual longitudinal acceleration"),
    # --- model selection and geometry ---
    Variable("model", "Integer", "parameter", 0, "",
             "Plant model: 0 = kinematic bicycle (paper eq. 1), 1 = dynamic single-track",
             0, 1),
    Variable("wheelbase", "Real", "parameter", 1.794, "m", "Wheelbase l (a + b)", 0.0),
    Variable("cog_to_front", "Real", "parameter", 0.758, "m", "CoG to front axle a", 0.0),
    Variable("cog_to_rear", "Real", "parameter", 1.036, "m", "CoG to rear axle b", 0.0),
    Variable("mass", "Real", "parameter", 683.0, "kg", "Vehicle mass m", 0.0),
    Variable("yaw_inertia", "Real", "parameter", 561.0, "kg.m2", "Yaw inertia Iz", 0.0),
    Variable("cornering_stiffness_front", "Real", "parameter", 24000.0, "N/rad",
             "Front axle cornering stiffness Cf", 0.0),
    Variable("cornering_stiffness_rear", "Real", "parameter", 21000.0, "N/rad",
             "Rear axle cornering stiffness Cr", 0.0),
    Variable("blend_speed_low", "Real", "parameter", 1.0, "m/s",
             "Below this speed the dynamic model is purely kinematic", 0.0),
    Variable("blend_speed_high", "Real", "parameter", 3.0, "m/s",
             "Above this speed the dynamic model is purely dynamic", 0.0),
    # --- actuators ---
    Variable("tau_steering", "Real", "parameter", 0.1, "s",
             "Time constant of the first-order steering filter", 0.0),
    Variable("tau_speed", "Real", "parameter", 0.1, "s",
             "Time constant of the first-order speed filter", 0.0),
    Variable("steering_max", "Real", "parameter", 25.0 * _DEG, "rad",
             "Steering angle limit (symmetric)", 0.0),
    Variable("steering_rate_max", "Real", "parameter", 1.0, "rad/s",
             "Steering rate limit", 0.0),
    Variable("speed_min", "Real", "parameter", 0.0, "m/s", "Lower speed limit"),
    Variable("speed_max", "Real", "parameter", 25.0, "m/s", "Upper speed limit"),
    Variable("accel_max", "Real", "parameter", 3.0, "m/s2", "Acceleration limit", 0.0),
    Variable("decel_max", "Real", "parameter", 6.0, "m/s2", "Deceleration limit", 0.0),
    # --- solver ---
    Variable("integration_step", "Real", "parameter", 1e-3, "s",
             "Fixed internal integration step (RK4)", 0.0),
    # --- noise ---
    Variable("seed", "Integer", "parameter", 1, "", "Seed of the plant's own PRNG"),
    Variable("noise_enabled", "Boolean", "parameter", True, "",
             "Master switch for sensor and process noise"),
    Variable("noise_x", "Real", "parameter", 0.001, "m", "Sensor noise std on x", 0.0),
    Variable("noise_y", "Real", "parameter", 0.001, "m", "Sensor noise std on y", 0.0),
    Variable("noise_yaw", "Real", "parameter", 1e-4, "rad", "Sensor noise std on yaw", 0.0),
    Variable("noise_speed", "Real", "parameter", 0.005, "m/s", "Sensor noise std on speed", 0.0),
    Variable("noise_yaw_rate", "Real", "parameter", 1e-4, "rad/s",
             "Sensor noise std on yaw rate", 0.0),
    Variable("process_noise_xy", "Real", "parameter", 0.001, "m/s0.5",
             "Process noise intensity on x and y (Wiener increment std per sqrt(s))", 0.0),
    Variable("process_noise_yaw", "Real", "parameter", 1e-4, "rad/s0.5",
             "Process noise intensity on yaw", 0.0),
    Variable("process_noise_speed", "Real", "parameter", 0.005, "m/s1.5",
             "Process noise intensity on speed", 0.0),
    # --- initial state ---
    Variable("x0", "Real", "parameter", 0.0, "m", "Initial x"),
    Variable("y0", "Real", "parameter", 0.0, "m", "Initial y"),
    Variable("yaw0", "Real", "parameter", 0.0, "rad", "Initial yaw"),
    Variable("speed0", "Real", "parameter", 0.0, "m/s", "Initial speed"),
    Variable("steering0", "Real", "parameter", 0.0, "rad", "Initial actual steering angle"),
)

BY_NAME: dict[str, Variable] = {v.name: v for v in VARIABLES}


def value_reference(name: str) -> int:
    """Value reference of ``name`` (0 is the independent variable ``time``)."""
    return 1 + [v.name for v in VARIABLES].index(name)


PARAMETERS: tuple[str, ...] = tuple(v.name for v in VARIABLES if v.causality == "parameter")
INPUTS: tuple[str, ...] = tuple(v.name for v in VARIABLES if v.causality == "input")
OUTPUTS: tuple[str, ...] = tuple(v.name for v in VARIABLES if v.causality == "output")
