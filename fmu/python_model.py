"""``PythonPlant``: the FMU's kinematic model in plain Python (no noise).

Same equations as ``fmu/src/model.c`` with vehicle_model = 0: kinematic bicycle (Alcala et
al. eq. 1) in standard axes at the rear axle, exact first-order rate-limited actuators, RK4 on
the pose at ``integration_step`` with the last sub-step shortened. It is the benchmark baseline
and a plain-Python plant for quick studies; it agrees with the FMU (noise off) to rounding.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from core.types import VehiclePose
from fmu.variables import BY_NAME

#: The parameters this model uses, with the FMU's defaults.
KINEMATIC_PARAMETERS: tuple[str, ...] = (
    "wheelbase", "tau_steering", "tau_speed", "steering_max", "steering_rate_max",
    "speed_min", "speed_max", "accel_max", "decel_max", "integration_step",
    "x0", "y0", "yaw0", "speed0", "steering0",
)  # fmt: skip
SUBSTEP_ROUNDING = 1e-9  # as in fmu/src/config.h


def first_order_rate_limited(
    z: float, target: float, tau: float, rate_up: float, rate_down: float, h: float
) -> float:
    """Exact z(h) of z' = clip((target - z)/tau, -rate_down, rate_up); tau = 0: no lag."""
    error = target - z
    direction = 1.0 if error > 0.0 else -1.0
    rate = rate_up if error > 0.0 else rate_down
    linear_error = tau * rate
    if abs(error) <= linear_error:
        return target - error * (math.exp(-h / tau) if tau > 0.0 else 0.0)
    saturated_time = (abs(error) - linear_error) / rate
    if saturated_time >= h:
        return z + direction * rate * h
    if tau == 0.0:
        return target
    return target - direction * linear_error * math.exp(-(h - saturated_time) / tau)


def wrap_angle(angle: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    wrapped = angle - 2.0 * math.pi * math.floor((angle + math.pi) / (2.0 * math.pi))
    if wrapped >= math.pi:
        wrapped -= 2.0 * math.pi
    return wrapped


class PythonPlant:
    """Kinematic bicycle plant with actuator filters and limits (noise-free)."""

    def __init__(self, parameters: Mapping[str, float] | None = None) -> None:
        values = {name: float(BY_NAME[name].start) for name in KINEMATIC_PARAMETERS}
        for name, value in (parameters or {}).items():
            if name == "vehicle_model" and value == 0:
                continue
            if name not in values:
                raise ValueError(f"PythonPlant has no parameter {name!r} (kinematic model only)")
            values[name] = float(value)
        if not all(math.isfinite(v) for v in values.values()):
            raise ValueError("PythonPlant parameters must be finite")
        if values["wheelbase"] <= 0.0 or values["integration_step"] <= 0.0:
            raise ValueError("wheelbase and integration_step must be > 0")
        if values["tau_steering"] < 0.0 or values["tau_speed"] < 0.0:
            raise ValueError("time constants must be >= 0")
        self.p = values
        self.time = 0.0
        self.x, self.y, self.yaw = values["x0"], values["y0"], values["yaw0"]
        self.speed, self.steering = values["speed0"], values["steering0"]
        self.steering_cmd = 0.0
        self.speed_cmd = 0.0

    def set_command(self, steering_angle: float, speed: float) -> None:
        """Commanded steering angle [rad] and speed [m/s], held over the next steps."""
        if not (math.isfinite(steering_angle) and math.isfinite(speed)):
            raise ValueError("commands must be finite")
        self.steering_cmd = steering_angle
        self.speed_cmd = speed

    def _sub_step(self, h: float, steering_target: float, speed_target: float) -> None:
        p = self.p
        steer = (
            self.steering,
            first_order_rate_limited(self.steering, steering_target, p["tau_steering"],
                                     p["steering_rate_max"], p["steering_rate_max"], 0.5 * h),
            first_order_rate_limited(self.steering, steering_target, p["tau_steering"],
                                     p["steering_rate_max"], p["steering_rate_max"], h),
        )  # fmt: skip
        speed = (
            self.speed,
            first_order_rate_limited(self.speed, speed_target, p["tau_speed"],
                                     p["accel_max"], p["decel_max"], 0.5 * h),
            first_order_rate_limited(self.speed, speed_target, p["tau_speed"],
                                     p["accel_max"], p["decel_max"], h),
        )  # fmt: skip
        yaw_rate = [v * math.tan(d) / p["wheelbase"] for v, d in zip(speed, steer, strict=True)]
        # RK4 on (x, y, yaw); eq. 1: x' = v cos yaw, y' = v sin yaw, yaw' = v tan(delta) / l
        yaw1 = self.yaw
        k1 = (speed[0] * math.cos(yaw1), speed[0] * math.sin(yaw1), yaw_rate[0])
        yaw2 = self.yaw + 0.5 * h * k1[2]
        k2 = (speed[1] * math.cos(yaw2), speed[1] * math.sin(yaw2), yaw_rate[1])
        yaw3 = self.yaw + 0.5 * h * k2[2]
        k3 = (speed[1] * math.cos(yaw3), speed[1] * math.sin(yaw3), yaw_rate[1])
        yaw4 = self.yaw + h * k3[2]
        k4 = (speed[2] * math.cos(yaw4), speed[2] * math.sin(yaw4), yaw_rate[2])
        w = h / 6.0
        self.x += w * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
        self.y += w * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
        self.yaw += w * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
        self.steering, self.speed = steer[2], speed[2]

    def do_step(self, dt: float) -> None:
        """Advance by dt [s] in integration_step sub-steps (the last one may be shorter)."""
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f"step size must be finite and > 0, got {dt!r}")
        p = self.p
        steering_target = min(max(self.steering_cmd, -p["steering_max"]), p["steering_max"])
        speed_target = min(max(self.speed_cmd, p["speed_min"]), p["speed_max"])
        h = p["integration_step"]
        whole = math.floor(dt / h + SUBSTEP_ROUNDING)
        rest = dt - whole * h
        if abs(rest) < SUBSTEP_ROUNDING * h:
            rest = 0.0
        if rest < 0.0:
            whole, rest = whole - 1, rest + h
        for _ in range(whole):
            self._sub_step(h, steering_target, speed_target)
        if rest > 0.0:
            self._sub_step(rest, steering_target, speed_target)
        self.time += dt

    def truth(self) -> VehiclePose:
        """The (noise-free) pose, yaw wrapped to [-pi, pi)."""
        return VehiclePose(
            x=self.x,
            y=self.y,
            yaw=wrap_angle(self.yaw),
            speed=self.speed,
            yaw_rate=self.speed * math.tan(self.steering) / self.p["wheelbase"],
            steering_angle=self.steering,
        )

    def measurement(self) -> VehiclePose:
        """What a sensor reports: this baseline model has no sensor noise, so the truth."""
        return self.truth()
