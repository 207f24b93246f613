"""A tiny ideal kinematic plant for controller tests and the SMC-reading experiment.

Plant: rear-axle kinematic bicycle in standard axes (paper eq. 1) with first-order lags on the
steering angle and the speed (tau = 0.1 s, NOTES.md), the steering clipped to +-25 degrees,
integrated by RK4 with 10 substeps per sample; zero-order hold of the command over Ts = 0.1 s,
lockstep like the FMU loop (measure at t_k, command, advance to t_k+1). Measurements carry
Gaussian noise (defaults = the FMU's: 1 mm on x and y, 1e-4 rad on yaw, 5 mm/s on speed,
1e-4 rad/s on yaw rate). Errors are evaluated on the TRUE pose in the reference frame, like the
bench's metrics.

    python tests/closed_loop_helpers.py        # prints the tables of docs/equations.md
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from controllers.registry import Controller, make_controller
from core.error_model import reference_frame_errors
from core.types import ReferenceSample, VehiclePose

WHEELBASE = 1.794  # CVC car [m]
SAMPLE_TIME = 0.1  # paper Ts [s]
TAU = 0.1  # actuator lag time constant [s]
STEERING_LIMIT = math.radians(25.0)  # plant steering clip [rad]
SUBSTEPS = 10
#: Sensor noise std: x, y [m], yaw [rad], speed [m/s], yaw rate [rad/s].
NOISE = (1e-3, 1e-3, 1e-4, 5e-3, 1e-4)

Reference = Callable[[float], ReferenceSample]


def straight_line(speed: float, heading: float = 0.0) -> Reference:
    """Straight path through the origin at constant speed [m/s]."""
    cos_h, sin_h = math.cos(heading), math.sin(heading)

    def sample(t: float) -> ReferenceSample:
        return ReferenceSample(speed * t * cos_h, speed * t * sin_h, heading, speed, 0.0, t=t)

    return sample


def accelerating_line(accel: float, top_speed: float) -> Reference:
    """Straight path along +x starting from rest: constant accel [m/s^2] up to top_speed [m/s]."""
    ramp_time = top_speed / accel

    def sample(t: float) -> ReferenceSample:
        if t < ramp_time:
            return ReferenceSample(0.5 * accel * t * t, 0.0, 0.0, accel * t, 0.0, accel, t=t)
        x = 0.5 * accel * ramp_time**2 + top_speed * (t - ramp_time)
        return ReferenceSample(x, 0.0, 0.0, top_speed, 0.0, t=t)

    return sample


def circle(radius: float, speed: float) -> Reference:
    """Counter-clockwise circle of radius [m] through the origin heading +x, centre (0, R)."""
    omega = speed / radius

    def sample(t: float) -> ReferenceSample:
        angle = omega * t
        yaw = math.atan2(math.sin(angle), math.cos(angle))
        return ReferenceSample(
            radius * math.sin(angle), radius * (1.0 - math.cos(angle)), yaw, speed, omega, t=t
        )

    return sample


def offset_pose(ref: ReferenceSample, lateral: float, heading: float) -> VehiclePose:
    """Pose `lateral` [m] left of the reference point, yaw offset `heading` [rad], at ref speed."""
    return VehiclePose(
        ref.x - lateral * math.sin(ref.yaw),
        ref.y + lateral * math.cos(ref.yaw),
        ref.yaw + heading,
        ref.speed,
    )


def _derivatives(
    state: tuple[float, float, float, float, float], steering_cmd: float, speed_cmd: float
) -> tuple[float, float, float, float, float]:
    _, _, yaw, speed, steering = state
    return (
        speed * math.cos(yaw),
        speed * math.sin(yaw),
        speed * math.tan(steering) / WHEELBASE,
        (speed_cmd - speed) / TAU,
        (steering_cmd - steering) / TAU,
    )


def advance(
    state: tuple[float, float, float, float, float],
    steering_cmd: float,
    speed_cmd: float,
    dt: float,
) -> tuple[float, float, float, float, float]:
    """Integrate the lagged kinematic bicycle over one sample (RK4, SUBSTEPS substeps)."""
    steering_cmd = max(-STEERING_LIMIT, min(STEERING_LIMIT, steering_cmd))
    h = dt / SUBSTEPS
    for _ in range(SUBSTEPS):
        k1 = _derivatives(state, steering_cmd, speed_cmd)
        k2 = _derivatives(
            tuple(s + 0.5 * h * d for s, d in zip(state, k1, strict=True)), steering_cmd, speed_cmd
        )
        k3 = _derivatives(
            tuple(s + 0.5 * h * d for s, d in zip(state, k2, strict=True)), steering_cmd, speed_cmd
        )
        k4 = _derivatives(
            tuple(s + h * d for s, d in zip(state, k3, strict=True)), steering_cmd, speed_cmd
        )
        state = tuple(
            s + h / 6.0 * (a + 2.0 * b + 2.0 * c + d)
            for s, a, b, c, d in zip(state, k1, k2, k3, k4, strict=True)
        )
    return state


@dataclass(frozen=True)
class ClosedLoopResult:
    """Per-sample arrays (length n): time, true reference-frame errors, commands, internals."""

    t: np.ndarray
    longitudinal_error: np.ndarray
    lateral_error: np.ndarray
    heading_error: np.ndarray
    steering_cmd: np.ndarray
    speed_cmd: np.ndarray
    s1: np.ndarray
    s2: np.ndarray
    status: np.ndarray

    def window(self, start: float) -> np.ndarray:
        """Boolean mask of the samples with t >= start [s]."""
        return self.t >= start

    def max_lateral_error(self, start: float = 0.0) -> float:
        """max |ye| [m] over t >= start."""
        return float(np.max(np.abs(self.lateral_error[self.window(start)])))

    def rms_steering_rate(self) -> float:
        """RMS of the commanded steering's sample-to-sample rate [rad/s]."""
        rate = np.diff(self.steering_cmd) / SAMPLE_TIME
        return float(np.sqrt(np.mean(rate * rate)))

    def saturated_fraction(self) -> float:
        """Share of samples with the steering-saturated status bit set."""
        return float(np.mean((self.status.astype(int) & 2) != 0))

    def converged_time(self, lateral_tol: float, heading_tol: float) -> float:
        """First time [s] after which |ye| < lateral_tol and |theta_e| < heading_tol for good."""
        inside = (np.abs(self.lateral_error) < lateral_tol) & (
            np.abs(self.heading_error) < heading_tol
        )
        outside = np.flatnonzero(~inside)
        if outside.size == 0:
            return float(self.t[0])
        if outside[-1] == inside.size - 1:
            return math.inf
        return float(self.t[outside[-1] + 1])


def run_closed_loop(
    controller: Controller,
    reference: Reference,
    duration: float,
    initial_pose: VehiclePose | None = None,
    noise: tuple[float, float, float, float, float] = NOISE,
    seed: int = 1,
    dt: float = SAMPLE_TIME,
) -> ClosedLoopResult:
    """Close controller over the lagged kinematic plant for `duration` [s] (initial steering 0)."""
    rng = np.random.default_rng(seed)
    pose = initial_pose if initial_pose is not None else offset_pose(reference(0.0), 0.0, 0.0)
    state = (pose.x, pose.y, pose.yaw, pose.speed, 0.0)
    n = round(duration / dt)
    rows = np.zeros((n, 9))
    controller.reset()
    for k in range(n):
        t = k * dt
        ref = reference(t)
        x, y, yaw, speed, steering = state
        yaw_rate = speed * math.tan(steering) / WHEELBASE
        e = (rng.standard_normal(5) * np.asarray(noise)).tolist()
        measurement = VehiclePose(
            x + e[0], y + e[1], yaw + e[2], speed + e[3], yaw_rate + e[4], steering
        )
        command = controller.step(measurement, ref, dt)
        internals = controller.internals
        true_error = reference_frame_errors(VehiclePose(x, y, yaw, speed), ref)
        rows[k] = (
            t,
            true_error.xe,
            true_error.ye,
            true_error.theta_e,
            command.steering_angle,
            command.speed,
            internals["s1"],
            internals["s2"],
            internals["status"],
        )
        state = advance(state, command.steering_angle, command.speed, dt)
    return ClosedLoopResult(*rows.T)


# --- the experiment behind the SMC default (docs/equations.md) -------------------------------

EXPERIMENT_CASES = ((10.0, 2.0), (10.0, 3.0), (20.0, 2.0), (20.0, 3.0))  # (radius m, speed m/s)
EXPERIMENT_DURATION = 40.0  # [s]
TRANSIENT = 5.0  # curve entry (plant starts with zero steering) excluded from "steady" [s]


def experiment_row(law: str, options: Mapping[str, object]) -> dict[str, float]:
    """Worst case over EXPERIMENT_CASES, starting on the circle at reference speed, noise seed 1."""
    worst = {"max_ye_cm": 0.0, "steady_max_ye_cm": 0.0, "rms_steer_rate": 0.0, "sat_pct": 0.0}
    for radius, speed in EXPERIMENT_CASES:
        result = run_closed_loop(
            make_controller(law, WHEELBASE, options=options),
            circle(radius, speed),
            EXPERIMENT_DURATION,
        )
        worst["max_ye_cm"] = max(worst["max_ye_cm"], 100.0 * result.max_lateral_error())
        worst["steady_max_ye_cm"] = max(
            worst["steady_max_ye_cm"], 100.0 * result.max_lateral_error(TRANSIENT)
        )
        worst["rms_steer_rate"] = max(worst["rms_steer_rate"], result.rms_steering_rate())
        worst["sat_pct"] = max(worst["sat_pct"], 100.0 * result.saturated_fraction())
    return worst


EXPERIMENT_VARIANTS: tuple[tuple[str, dict[str, object]], ...] = (
    ("lyapunov", {"error_frame": "real"}),
    ("lyapunov", {"error_frame": "reference"}),
    *(
        ("smc", {"eq24_reading": reading, "derivation": derivation, **switching})
        for reading in ("printed", "reaching_law")
        for switching in (
            {"switching": "sign"},
            {"switching": "sat", "boundary_layer": 0.1},
            {"switching": "sat", "boundary_layer": 0.5},
            {"switching": "tanh", "boundary_layer": 0.1},
            {"switching": "tanh", "boundary_layer": 0.5},
        )
        for derivation in ("sequential", "joint")
    ),
)


def _describe(options: Mapping[str, object]) -> str:
    return ", ".join(f"{name}={value}" for name, value in options.items())


def experiment_table() -> str:
    """Markdown table: each variant's worst case over the circles of EXPERIMENT_CASES."""
    lines = [
        "| law | options | max abs(ye) [cm] | max abs(ye), t >= 5 s [cm] "
        "| RMS steering rate [rad/s] | steering saturated [%] |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for law, options in EXPERIMENT_VARIANTS:
        row = experiment_row(law, options)
        lines.append(
            f"| {law} | {_describe(options)} | {row['max_ye_cm']:.2f} "
            f"| {row['steady_max_ye_cm']:.2f} | {row['rms_steer_rate']:.3f} "
            f"| {row['sat_pct']:.1f} |"
        )
    return "\n".join(lines)


#: (path name, reference, lateral offset m, heading offset rad) of the convergence table.
CONVERGENCE_CASES: tuple[tuple[str, Reference, float, float], ...] = tuple(
    (name, reference, lateral, heading)
    for name, reference in (
        ("line 2.5 m/s", straight_line(2.5)),
        ("R=15 m 2.5 m/s", circle(15.0, 2.5)),
    )
    for lateral, heading in (
        (1.0, 0.0),
        (0.0, math.radians(20.0)),
        (1.0, math.radians(20.0)),
        (-1.0, -math.radians(20.0)),
        (3.0, math.radians(60.0)),
    )
)
CONVERGENCE_VARIANTS: tuple[tuple[str, dict[str, object]], ...] = (
    ("lyapunov", {"error_frame": "real"}),
    ("lyapunov", {"error_frame": "reference"}),
    ("smc", {"derivation": "sequential"}),
    ("smc", {"derivation": "joint"}),
    ("smc", {"eq24_reading": "reaching_law", "switching": "sat", "boundary_layer": 0.5}),
)
#: Convergence = |ye| < 5 cm and |theta_e| < 2 degrees from then on.
CONVERGED_LATERAL = 0.05
CONVERGED_HEADING = math.radians(2.0)


def convergence_table(duration: float = 40.0) -> str:
    """Markdown table: time to converge [s] from initial offsets (others default options)."""
    header = " | ".join(f"{law} {_describe(options)}" for law, options in CONVERGENCE_VARIANTS)
    lines = [f"| path | offset | {header} |", "|---|---|" + "---:|" * len(CONVERGENCE_VARIANTS)]
    for name, reference, lateral, heading in CONVERGENCE_CASES:
        cells = []
        for law, options in CONVERGENCE_VARIANTS:
            result = run_closed_loop(
                make_controller(law, WHEELBASE, options=options),
                reference,
                duration,
                offset_pose(reference(0.0), lateral, heading),
            )
            cells.append(f"{result.converged_time(CONVERGED_LATERAL, CONVERGED_HEADING):.1f}")
        offset = f"{lateral:+.0f} m, {math.degrees(heading):+.0f} deg"
        lines.append(f"| {name} | {offset} | {' | '.join(cells)} |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(experiment_table())
    print()
    print(convergence_table())
