"""Bad parameters, inputs and calls give error statuses with a clear log message, never a
crash or NaN. The FMU runs in a child process, so a crash fails these tests instead of
killing pytest."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from fmu.plant import Plant

BAD_PARAMETERS: dict[str, tuple[dict[str, float | int], str]] = {
    "wheelbase_zero": ({"wheelbase": 0.0}, "wheelbase"),
    "wheelbase_negative": ({"wheelbase": -1.0}, "wheelbase"),
    "tau_steering_negative": ({"tau_steering": -0.1}, "tau_steering"),
    "tau_speed_negative": ({"tau_speed": -0.1}, "tau_speed"),
    "integration_step_zero": ({"integration_step": 0.0}, "integration_step"),
    "speed_limits_crossed": ({"speed_min": 5.0, "speed_max": 1.0}, "speed_min"),
    "blend_crossed": ({"vehicle_model": 1, "blend_speed_low": 4.0, "blend_speed_high": 2.0},
                      "blend_speed_low"),
    "mass_zero_dynamic": ({"vehicle_model": 1, "mass": 0.0}, "mass"),
    "inertia_negative_dynamic": ({"vehicle_model": 1, "yaw_inertia": -5.0}, "yaw_inertia"),
    "stiffness_zero_dynamic": ({"vehicle_model": 1, "cornering_stiffness_rear": 0.0},
                               "cornering_stiffness_rear"),
    "geometry_mismatch_dynamic": ({"vehicle_model": 1, "cog_to_front": 1.0}, "wheelbase"),
    "model_unknown": ({"vehicle_model": 7}, "vehicle_model"),
    "mass_negative_kinematic": ({"vehicle_model": 0, "mass": -1.0}, "mass"),
    "stiffness_zero_kinematic": ({"cornering_stiffness_front": 0.0}, "cornering_stiffness_front"),
    "blend_low_zero_kinematic": ({"blend_speed_low": 0.0}, "blend_speed_low"),
    "steering_max_half_pi": ({"steering_max": 0.5 * math.pi}, "steering_max"),
    "noise_negative": ({"noise_x": -1.0}, "noise"),
    "speed0_outside_limits": ({"speed0": 30.0}, "speed0"),
    "wheelbase_nan": ({"wheelbase": math.nan}, "wheelbase"),
    "x0_inf": ({"x0": math.inf}, "x0"),
}  # fmt: skip

CHILD = textwrap.dedent(
    """
    import json, math, sys
    from fmu.plant import Plant, PlantError
    cases = json.loads(sys.argv[1])
    fmu_paths = {int(k): v for k, v in json.loads(sys.argv[2]).items()}
    result = {}

    def attempt(key, action):
        try:
            action()
            result[key] = "no error"
        except PlantError as error:
            result[key] = "PlantError: " + str(error)

    for version, path in fmu_paths.items():
        for name, parameters in cases.items():
            attempt(f"{version}:{name}", lambda: Plant(parameters, version, path).close())
        with Plant({"noise_enabled": False}, version, path) as plant:
            plant.set_command(0.1, 2.0)
            plant.do_step(0.1)
            before = plant.outputs()
            for key, command in [("nan_steering", (math.nan, 1.0)),
                                 ("inf_speed", (0.0, math.inf))]:
                attempt(f"{version}:{key}", lambda c=command: plant.set_command(*c))
            for key, step in [("step_zero", 0.0), ("step_negative", -0.1),
                              ("step_nan", math.nan)]:
                attempt(f"{version}:{key}", lambda s=step: plant.do_step(s))
            plant.time += 1.0  # a communication point that is not the FMU's time
            attempt(f"{version}:time_mismatch", lambda: plant.do_step(0.1))
            plant.time -= 1.0
            slave = plant._slave
            setter = slave.setReal if version == 2 else slave.setFloat64
            attempt(f"{version}:set_output",
                    lambda: plant._guarded(lambda: setter([3], [1.0]), "set"))
            attempt(f"{version}:set_fixed_parameter",
                    lambda: plant._guarded(lambda: setter([17], [2.0]), "set"))
            getter = slave.getReal if version == 2 else slave.getFloat64
            attempt(f"{version}:unknown_vr", lambda: plant._guarded(lambda: getter([999]), "get"))
            attempt(f"{version}:garbage_state", lambda: plant.deserialize_state(b"x" * 64))
            result[f"{version}:unchanged"] = plant.outputs() == before
            plant.do_step(0.1)  # still usable after the rejected calls
            result[f"{version}:finite"] = all(math.isfinite(v) for v in plant.outputs().values())
    print(json.dumps(result))
    """
)


@pytest.fixture(scope="module")
def child_results(fmu_paths: dict[int, Path]) -> dict[str, object]:
    cases = {name: parameters for name, (parameters, _) in BAD_PARAMETERS.items()}
    completed = subprocess.run(
        [sys.executable, "-c", CHILD, json.dumps(cases),
         json.dumps({str(k): str(v) for k, v in fmu_paths.items()})],
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert completed.returncode == 0, f"child crashed: {completed.returncode}\n{completed.stderr}"
    return json.loads(completed.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("fmi_version", [2, 3])
@pytest.mark.parametrize("case", sorted(BAD_PARAMETERS))
def test_bad_parameter_is_an_error_naming_it(
    child_results: dict[str, object], fmi_version: int, case: str
) -> None:
    message = str(child_results[f"{fmi_version}:{case}"])
    assert message.startswith("PlantError: ")
    assert "[error]" in message  # the FMU's own log message reached the importer
    assert BAD_PARAMETERS[case][1] in message


@pytest.mark.parametrize("fmi_version", [2, 3])
@pytest.mark.parametrize(
    ("case", "needle"),
    [("nan_steering", "steering_cmd must be finite"), ("inf_speed", "speed_cmd must be finite"),
     ("step_zero", "step size"), ("step_negative", "step size"), ("step_nan", "step size"),
     ("time_mismatch", "does not match"), ("set_output", "cannot be set"),
     ("set_fixed_parameter", "fixed"), ("unknown_vr", "unknown value reference"),
     ("garbage_state", "DeserializeFMUState")],
)  # fmt: skip
def test_bad_input_or_call_is_an_error(
    child_results: dict[str, object], fmi_version: int, case: str, needle: str
) -> None:
    message = str(child_results[f"{fmi_version}:{case}"])
    assert message.startswith("PlantError: ") and needle in message


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_rejected_calls_leave_the_plant_usable(
    child_results: dict[str, object], fmi_version: int
) -> None:
    assert child_results[f"{fmi_version}:unchanged"] is True
    assert child_results[f"{fmi_version}:finite"] is True


def test_unknown_parameter_name_is_a_value_error(fmu_paths: dict[int, Path]) -> None:
    with pytest.raises(ValueError, match="'wheel_base'"):
        Plant({"wheel_base": 2.0}, 2, fmu_paths[2])
    with pytest.raises(ValueError, match="'x' is a plant output"):
        Plant({"x": 2.0}, 2, fmu_paths[2])
