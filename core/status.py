"""Bit field of a controller's `status` internal (carried by the CAN diagnostics message).

bit0 SPEED_GUARD         the low-speed guard replaced |v| < guard_speed in phi = atan(l w / v)
bit1 STEERING_SATURATED  the steering angle was clipped to +-steering_max
bit2 SINGULARITY_GUARD   a denominator of the SMC (D, cos(theta_e), v cos(theta_e) + k3)
                         was clamped away from zero
bit3 SPEED_ANTI_WINDUP   the speed command was clipped to [speed_min, speed_max]; for the SMC
                         the v_c integrator was frozen at that limit (clamping anti-windup)
bit4, bit5               set by the CAN nodes (inputs stale, plant-side safe stop; codec.py)
bit6 SOLVER_FALLBACK     an optimisation-based law (MPC) had no solution and sent its
                         documented safe command
"""

from __future__ import annotations

from enum import IntFlag


class ControllerStatus(IntFlag):
    """Flags OR-ed into `internals["status"]` (stored there as a float holding the int)."""

    OK = 0
    SPEED_GUARD = 1
    STEERING_SATURATED = 2
    SINGULARITY_GUARD = 4
    SPEED_ANTI_WINDUP = 8
    SOLVER_FALLBACK = 64
