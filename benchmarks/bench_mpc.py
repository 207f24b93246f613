"""MPC solve-time benchmark (issue 10): time per MPC step (stage models, QP update, OSQP
solve) in closed loop through the plant FMU, p50 / p99 / max, CPU time of the controller's
thread and wall clock; ratio against the Lyapunov law's step measured in the same run.

    python benchmarks/bench_mpc.py [--scenario paper] [--repeats 3]

Each figure is the median over repeats of that run's percentile (the machine is shared and
noisy: the wall clock includes preemption by other processes, the CPU time does not).
Target: p99 <= 10 ms per step (Ts = 100 ms).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import canloop  # noqa: F401  (one BLAS thread, before numpy loads)
from canloop.scenarios import load_scenario
from canloop.sim import run_closed_loop
from controllers.registry import make_controller

TARGET_P99_MS = 10.0


def mpc_run(scenario: str) -> dict[str, float]:
    """One closed-loop run of the MPC; its solver statistics."""
    import canloop.sim as sim

    built: list[object] = []
    original = sim.make_controller

    def keep(*args: object, **kwargs: object) -> object:
        controller = original(*args, **kwargs)  # type: ignore[arg-type]
        built.append(controller)
        return controller

    sim.make_controller = keep  # type: ignore[assignment]
    try:
        result = run_closed_loop(load_scenario(scenario), "mpc")
    finally:
        sim.make_controller = original
    stats = built[0].solver_stats()  # type: ignore[attr-defined]
    stats["max_lateral_cm"] = 100.0 * result.metrics.max_lateral_error
    return stats


def lyapunov_step_ms(scenario: str, batch: int = 2000) -> float:
    sc = load_scenario(scenario)
    reference = sc.build_reference()
    refs = [reference.sample(k) for k in range(min(batch, len(reference)))]
    pose = sc.initial_pose()
    law = make_controller("lyapunov")
    start = time.thread_time()
    for ref in refs:
        law.step(pose, ref, sc.ts)
    return (time.thread_time() - start) / len(refs) * 1e3


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    runs = [mpc_run(args.scenario) for _ in range(args.repeats)]
    baseline = statistics.median(lyapunov_step_ms(args.scenario) for _ in range(args.repeats))

    def med(key: str) -> float:
        return statistics.median(run[key] for run in runs)

    print(f"scenario {args.scenario}: {int(runs[0]['steps'])} steps per run, "
          f"{args.repeats} runs, fallbacks {[int(r['fallbacks']) for r in runs]}, "
          f"max lateral error {med('max_lateral_cm'):.2f} cm")  # fmt: skip
    for label, key in (("CPU", "solve_cpu"), ("wall", "solve")):
        p50, p99, top = (med(f"{key}_{q}_ms") for q in ("p50", "p99", "max"))
        print(f"MPC step {label:>4}: p50 {p50:6.2f} ms   p99 {p99:6.2f} ms   max {top:7.2f} ms")
    p99 = med("solve_cpu_p99_ms")
    print(f"Lyapunov step (CPU, same run): {baseline:.4f} ms; MPC p50 / Lyapunov = "
          f"{med('solve_cpu_p50_ms') / baseline:.0f}x")  # fmt: skip
    verdict = "PASS" if p99 <= TARGET_P99_MS else "FAIL"
    print(f"target: MPC p99 <= {TARGET_P99_MS:g} ms (CPU): {p99:.2f} ms {verdict}; "
          f"wall-clock p99 {med('solve_p99_ms'):.2f} ms (load average "
          f"{np.round(np.array(__import__('os').getloadavg()), 1).tolist()})")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
