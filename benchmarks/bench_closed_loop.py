"""Closed-loop benchmark (issue 3): controller step time, closed-loop steps/s through the plant
FMU, and the ratio against the same loop with the plain-numpy plant (fmu/python_model.py),
all measured in the same process and run.

    python benchmarks/bench_closed_loop.py [--scenario paper] [--repeats 5]

Figures are medians over repeats (the machine is shared and noisy). Target: >= 20,000
closed-loop steps/s for the kinematic plant (a 250 s scenario in well under a second).
"""

from __future__ import annotations

import argparse

from timing import median_seconds

from canloop.scenarios import load_scenario
from canloop.sim import run_closed_loop
from controllers.registry import make_controller
from fmu.python_model import KINEMATIC_PARAMETERS, PythonPlant

TARGET_STEPS_PER_S = 20_000


def controller_step_us(law: str, repeats: int, batch: int = 5000) -> float:
    scenario = load_scenario("paper")
    reference = scenario.build_reference()
    refs = [reference.sample(k) for k in range(min(batch, len(reference)))]
    poses = [scenario.initial_pose()] * len(refs)
    controller = make_controller(law)

    def run() -> None:
        for pose, ref in zip(poses, refs, strict=True):
            controller.step(pose, ref, 0.1)

    return median_seconds(run, repeats) / len(refs) * 1e6


def numpy_plant(params: dict[str, float | int | bool]) -> PythonPlant:
    """The plain-numpy plant with the scenario's kinematic parameters (it has no noise)."""
    return PythonPlant({k: v for k, v in params.items() if k in KINEMATIC_PARAMETERS})


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    scenario = load_scenario(args.scenario)
    scenario.build_reference()  # planned once, outside the timings

    print(f"scenario {scenario.name}: {len(scenario.build_reference())} samples, Ts {scenario.ts}")
    print(f"{'law':<10}{'ctrl step us':>14}{'FMU loop st/s':>16}{'numpy loop st/s':>17}"
          f"{'ratio':>8}{'target':>9}")  # fmt: skip
    for law in ("lyapunov", "smc"):
        step_us = controller_step_us(law, args.repeats)
        n = run_closed_loop(scenario, law).metrics.samples  # warm-up; also the step count
        fmu_s = median_seconds(lambda law=law: run_closed_loop(scenario, law), args.repeats)
        numpy_s = median_seconds(
            lambda law=law: run_closed_loop(scenario, law, plant_factory=numpy_plant),
            args.repeats,
        )
        fmu_rate, numpy_rate = n / fmu_s, n / numpy_s
        verdict = "met" if fmu_rate >= TARGET_STEPS_PER_S else "MISSED"
        print(f"{law:<10}{step_us:>14.1f}{fmu_rate:>16,.0f}{numpy_rate:>17,.0f}"
              f"{fmu_rate / numpy_rate:>7.1f}x{verdict:>9}")  # fmt: skip
    print("ratio = FMU loop rate / plain-numpy loop rate (same controller, same process; the")
    print("FMU also draws the scenario's sensor and process noise, the numpy plant has none)")


if __name__ == "__main__":
    main()
