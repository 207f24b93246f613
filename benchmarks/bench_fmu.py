"""Plant FMU micro-benchmark: us per doStep, per set/get, per closed-plant step, and the ratio
against the plain-Python model (fmu/python_model.py) in the same process.

    python benchmarks/bench_fmu.py [--fmi-version 2|3] [--repeats 7]

Each figure is the median over repeats of the mean over a batch; the machine is shared and
noisy, so expect 10-30 % spread between runs. Communication step 0.1 s, internal step 1 ms,
default parameters (kinematic model, sensor and process noise on).
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

from fmu.plant import Plant
from fmu.python_model import PythonPlant
from fmu.variables import OUTPUTS, value_reference

COMMUNICATION_STEP = 0.1  # s (paper Ts)
BATCH = 2000


def per_call_us(action: Callable[[], object], repeats: int, batch: int = BATCH) -> float:
    """Median over ``repeats`` of the mean wall time of ``batch`` calls, in microseconds."""
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(batch):
            action()
        samples.append((time.perf_counter() - start) / batch * 1e6)
    return statistics.median(samples)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmi-version", type=int, choices=(2, 3), default=2)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    repeats = args.repeats

    with Plant(fmi_version=args.fmi_version) as plant:
        plant.set_command(0.1, 5.0)
        slave = plant._slave
        output_vrs = [value_reference(name) for name in OUTPUTS]
        input_vrs = [value_reference("steering_cmd"), value_reference("speed_cmd")]
        get = slave.getReal if args.fmi_version == 2 else slave.getFloat64
        set_ = slave.setReal if args.fmi_version == 2 else slave.setFloat64

        def fmpy_do_step() -> None:
            slave.doStep(plant.time, COMMUNICATION_STEP)
            plant.time += COMMUNICATION_STEP

        def closed_plant_step() -> None:
            plant.set_command(0.1, 5.0)
            plant.do_step(COMMUNICATION_STEP)
            plant.measurement()

        results = {
            "doStep via fmpy FMU slave": per_call_us(fmpy_do_step, repeats),
            "doStep via Plant (ctypes, preallocated)": per_call_us(
                lambda: plant.do_step(COMMUNICATION_STEP), repeats
            ),
            "setReal 2 inputs via fmpy": per_call_us(lambda: set_(input_vrs, [0.1, 5.0]), repeats),
            "getReal 13 outputs via fmpy": per_call_us(lambda: get(output_vrs), repeats),
            "Plant.set_command": per_call_us(lambda: plant.set_command(0.1, 5.0), repeats),
            "Plant.measurement (one getReal)": per_call_us(plant.measurement, repeats),
            "closed-plant step (set + doStep + get)": per_call_us(closed_plant_step, repeats),
        }

    python_plant = PythonPlant()

    def python_step() -> None:
        python_plant.set_command(0.1, 5.0)
        python_plant.do_step(COMMUNICATION_STEP)
        python_plant.truth()

    python_us = per_call_us(python_step, repeats, batch=50)
    fmu_us = results["closed-plant step (set + doStep + get)"]

    print(f"FMI {args.fmi_version}.0, comm step {COMMUNICATION_STEP} s, internal step 1 ms, "
          f"median of {repeats} (noisy shared machine)")  # fmt: skip
    for label, value in results.items():
        print(f"  {label:<42} {value:9.2f} us")
    print(f"  {'PythonPlant step (plain Python, no noise)':<42} {python_us:9.2f} us")
    print(f"  {'speed-up FMU vs PythonPlant':<42} {python_us / fmu_us:9.1f} x")


if __name__ == "__main__":
    main()
