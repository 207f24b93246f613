"""Actuator-lag compensation for any law: predict, then control (a Smith-predictor-like
wrapper; options ``lag_compensation``, ``lag_tau``, ``lag_delay`` of every law).

The command computed at t_k acts through the first-order steering and speed lags (tau) and
the zero-order hold of the sample. With lag_compensation="predict" the wrapped law is fed
the state and the reference H = lag_tau + lag_delay Ts later instead of now:

* the car: the kinematic bicycle (paper eq. 1) integrated from the measurement over H
  (midpoint, steps of at most 10 ms), its steering and speed relaxing towards the previous
  command with time constant lag_tau:  phi' = (phi_c,k-1 - phi) / tau,
  v' = (v_c,k-1 - v) / tau,  x' = v cos(theta),  y' = v sin(theta),  theta' = v tan(phi) / l;
* the reference: extrapolated over H with its own v_d', omega_d' (controllers/geometry.py).

"none" (default) passes everything through unchanged. The internals are the wrapped law's,
i.e. the errors of the predicted state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from controllers.geometry import advance_reference
from controllers.parameters import param
from controllers.validation import (
    check_choice,
    check_non_negative,
    check_positive,
    check_step_inputs,
)
from core.controller import Controller
from core.types import Command, ReferenceSample, VehiclePose

MODES = ("none", "predict")
MAX_SUBSTEP = 0.01  # [s]


@dataclass(frozen=True, slots=True)
class LagCompensationOptions:
    """Wrapper options every law accepts."""

    lag_compensation: str = param("none", "", "predict the pose over the lag first", MODES)
    lag_tau: float = param(0.1, "s", "actuator lag tau (the paper's input filters: 0.1 s)")
    lag_delay: float = param(0.5, "samples", "extra prediction for the hold (0.5 = ZOH)")

    def __post_init__(self) -> None:
        check_choice("option lag_compensation", self.lag_compensation, MODES)
        object.__setattr__(self, "lag_tau", check_positive("option lag_tau", self.lag_tau))
        object.__setattr__(self, "lag_delay",
                           check_non_negative("option lag_delay", self.lag_delay))


def predict_pose(
    pose: VehiclePose, command: Command, horizon: float, wheelbase: float, tau: float
) -> VehiclePose:
    """The kinematic bicycle over ``horizon`` [s] under the held ``command`` (module doc)."""
    if horizon <= 0.0:
        return pose
    steps = max(1, math.ceil(horizon / MAX_SUBSTEP))
    h = horizon / steps
    x, y, yaw = pose.x, pose.y, pose.yaw
    phi, v = pose.steering_angle, pose.speed
    decay = math.exp(-h / tau)
    for _ in range(steps):
        phi_next = command.steering_angle + (phi - command.steering_angle) * decay
        v_next = command.speed + (v - command.speed) * decay
        v_mid, phi_mid = 0.5 * (v + v_next), 0.5 * (phi + phi_next)
        w_mid = v_mid * math.tan(phi_mid) / wheelbase
        yaw_mid = yaw + 0.5 * h * w_mid
        x += h * v_mid * math.cos(yaw_mid)
        y += h * v_mid * math.sin(yaw_mid)
        yaw += h * w_mid
        phi, v = phi_next, v_next
    return VehiclePose(x, y, yaw, v, v * math.tan(phi) / wheelbase, phi)


class LagCompensated:
    """A law fed the predicted pose and reference (module docstring)."""

    def __init__(
        self, inner: Controller, wheelbase: float, options: LagCompensationOptions, law: str
    ) -> None:
        self.inner = inner
        self.wheelbase = check_positive("wheelbase", wheelbase)
        self.options = options
        self.law = law
        self._previous: Command | None = None

    def reset(self) -> None:
        self.inner.reset()
        self._previous = None

    @property
    def internals(self) -> dict[str, float]:
        return self.inner.internals

    def __getattr__(self, name: str) -> object:  # solver_stats() etc. of the wrapped law
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    def step(self, measurement: VehiclePose, reference: ReferenceSample, dt: float) -> Command:
        """Predict over H = lag_tau + lag_delay dt, then run the wrapped law."""
        check_step_inputs(measurement, reference, dt)
        horizon = self.options.lag_tau + self.options.lag_delay * dt
        held = self._previous or Command(measurement.steering_angle, measurement.speed)
        try:
            predicted = predict_pose(measurement, held, horizon, self.wheelbase,
                                     self.options.lag_tau)  # fmt: skip
        except ValueError:  # math.cos of an overflowed yaw (absurd inputs)
            predicted = measurement
        ahead = advance_reference(reference, horizon)
        if not all(map(math.isfinite, (predicted.x, predicted.y, predicted.yaw,
                                       predicted.speed, predicted.yaw_rate))):  # fmt: skip
            predicted = measurement  # overflow on absurd inputs: no prediction
        command = self.inner.step(predicted, ahead, dt)
        self._previous = command
        return command
