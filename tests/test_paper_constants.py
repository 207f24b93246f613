"""The constants the paper (and the authors' later work on the same car, NOTES.md) fixes, as
literal values: a change of a default in the code fails here, not only where a run happens to
saturate. Each value is written out from the paper, never read back from the code's defaults.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from canloop.scenarios import load_scenario
from controllers import lyapunov, sliding_mode, steering
from controllers.registry import default_gains
from core import planner
from core.metrics import chattering_index
from fmu.variables import BY_NAME

DEG = math.pi / 180.0


def test_lyapunov_gains_are_the_papers() -> None:  # Section IV.A: k1 = 0.9, k2 = 1.1, k3 = 3
    assert default_gains("lyapunov") == {"k1": 0.9, "k2": 1.1, "k3": 3.0}
    assert (lyapunov.K1, lyapunov.K2, lyapunov.K3) == (0.9, 1.1, 3.0)


def test_smc_gains_are_table_one() -> None:
    assert default_gains("smc") == {
        "k1": 0.22, "k2": 2.0, "k3": 2.55, "P1": 0.48, "Q1": 0.048, "P2": 3.7, "Q2": 0.3,
    }  # fmt: skip
    assert (sliding_mode.K1, sliding_mode.K2, sliding_mode.P2, sliding_mode.Q2) == (
        0.22, 2.0, 3.7, 0.3,
    )  # fmt: skip


def test_sample_time_is_a_tenth_of_a_second() -> None:
    assert planner.DEFAULT_TS == 0.1
    assert load_scenario("paper").ts == 0.1


def test_steering_limit_is_25_degrees_in_the_controller_and_the_plant() -> None:
    assert pytest.approx(25.0 * DEG, abs=0.0) == steering.DEFAULT_STEERING_MAX
    assert BY_NAME["steering_max"].start == pytest.approx(25.0 * DEG, abs=0.0)


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("wheelbase", 1.794),  # l = a + b [m]
        ("cog_to_front", 0.758),  # a [m]
        ("cog_to_rear", 1.036),  # b [m]
        ("mass", 683.0),  # [kg]
        ("yaw_inertia", 561.0),  # Iz [kg m^2]
        ("cornering_stiffness_front", 24000.0),  # Cf [N/rad]
        ("cornering_stiffness_rear", 21000.0),  # Cr [N/rad]
        ("tau_steering", 0.1),  # first-order input filters, tau = 0.1 s (Section IV)
        ("tau_speed", 0.1),
        ("noise_x", 0.001),  # sensor noise std: 1 mm on x, y
        ("noise_y", 0.001),
        ("noise_yaw", 1e-4),  # 1e-4 rad on yaw
        ("noise_speed", 0.005),  # 5 mm/s on speed
    ],
)
def test_the_cvc_car_and_the_papers_noise_are_the_plant_defaults(name: str, value: float) -> None:
    assert BY_NAME[name].start == value


def test_the_paper_scenario_uses_the_papers_noise_and_lags() -> None:
    plant = load_scenario("paper").plant
    for name, value in (("noise_x", 0.001), ("noise_y", 0.001), ("noise_yaw", 1e-4),
                        ("noise_speed", 0.005), ("tau_steering", 0.1), ("tau_speed", 0.1)):
        assert plant.get(name, BY_NAME[name].start) == value, name


@pytest.mark.parametrize(("frequency", "above"), [(0.9, False), (1.1, True)])
def test_chattering_cutoff_is_one_hertz(frequency: float, above: bool) -> None:
    """A pure tone just below 1 Hz has (almost) no power above the cutoff; just above, all."""
    ts, n = 0.1, 2000  # 200 s: 0.005 Hz bins, so 0.9 and 1.1 Hz fall on bins
    t = np.arange(n) * ts
    share = chattering_index(np.sin(2.0 * math.pi * frequency * t), ts)
    assert share == pytest.approx(1.0 if above else 0.0, abs=1e-6)


def test_the_run_metrics_use_the_one_hertz_cutoff() -> None:
    import inspect

    from core.metrics import compute_metrics

    assert inspect.signature(compute_metrics).parameters["chatter_cutoff_hz"].default == 1.0
