"""Build, validation, exported symbols, caching, CLI and exchange with an independent
FMI importer (libcosim, the Open Simulation Platform's co-simulation library)."""

from __future__ import annotations

import ctypes
import json
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import fmpy
import pytest
from fmpy.validation import validate_fmu

from canloop.cli import main
from fmu import build, model_description
from fmu.variables import OUTPUTS, VARIABLES

FMI3_FUNCTIONS_HEADER = Path(fmpy.__file__).parent / "c-code" / "fmi3Functions.h"


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_fmpy_validation_finds_no_problems(fmu_paths: dict[int, Path], fmi_version: int) -> None:
    assert validate_fmu(str(fmu_paths[fmi_version])) == []


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_fmu_contents(fmu_paths: dict[int, Path], fmi_version: int) -> None:
    names = set(zipfile.ZipFile(fmu_paths[fmi_version]).namelist())
    binary = "binaries/linux64/" if fmi_version == 2 else "binaries/x86_64-linux/"
    assert binary + "VehiclePlant.so" in names
    assert {"modelDescription.xml", "sources/model.c", "sources/variables.h"} <= names
    assert ("sources/buildDescription.xml" in names) == (fmi_version == 3)
    description = fmpy.read_model_description(str(fmu_paths[fmi_version]))
    assert description.coSimulation.canHandleVariableCommunicationStepSize
    assert description.coSimulation.canGetAndSetFMUstate
    assert description.coSimulation.canSerializeFMUstate
    by_name = {v.name: v for v in description.modelVariables}
    for variable in VARIABLES:
        assert by_name[variable.name].unit == (variable.unit or None), variable.name
        assert by_name[variable.name].description == variable.description


def test_checked_in_header_is_the_generated_one() -> None:
    assert (build.SOURCE_DIR / "variables.h").read_text() == model_description.variables_header()


def _extract_binary(fmu_path: Path, tmp_path: Path) -> ctypes.CDLL:
    unzip_dir = tmp_path / fmu_path.stem
    fmpy.extract(str(fmu_path), str(unzip_dir))
    return ctypes.CDLL(str(next(unzip_dir.glob("binaries/*/VehiclePlant.so"))))


def test_fmi3_binary_exports_every_fmi3_function_and_hides_the_rest(
    fmu_paths: dict[int, Path], tmp_path: Path
) -> None:
    library = _extract_binary(fmu_paths[3], tmp_path)
    header = FMI3_FUNCTIONS_HEADER.read_text()
    names = [line.split()[1] for line in header.splitlines() if line.startswith("#define fmi3")]
    names = [n for n in names if n not in ("fmi3Version", "fmi3Functions_h")]
    assert len(names) == 75
    for name in names:
        assert hasattr(library, name), name
    for internal in ("model_do_step", "instance_new", "ziggurat_init"):
        assert not hasattr(library, internal)


def test_ensure_fmu_builds_once_and_caches(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, fmu_paths: dict[int, Path]
) -> None:
    monkeypatch.setenv("CANLOOP_CACHE_DIR", str(tmp_path))
    first = build.ensure_fmu(2)
    assert first.is_relative_to(tmp_path) and first.is_file()
    stamp = first.stat().st_mtime_ns
    assert build.ensure_fmu(2) == first and first.stat().st_mtime_ns == stamp
    # with a fixed build time (SOURCE_DATE_EPOCH) two builds are identical byte for byte
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")
    again = [build.build_fmu(2, tmp_path / name).read_bytes() for name in ("a", "b")]
    assert again[0] == again[1]
    description = fmpy.read_model_description(str(tmp_path / "a" / "VehiclePlant.fmu"))
    assert description.generationDateAndTime == "2023-11-14T22:13:20Z"


def test_cli_info_lists_every_variable(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["fmu", "info", "--fmi-version", "3"]) == 0
    text = capsys.readouterr().out
    assert all(f" {variable.name} " in text for variable in VARIABLES)
    assert "Float64" in text and "m/s2" in text


def test_cli_export_to_a_file_is_a_one_line_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    target = tmp_path / "file"
    target.write_text("")
    assert main(["fmu", "export", "-o", str(target)]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "not a directory" in error


EXCHANGE = textwrap.dedent(
    """
    import json, sys
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave
    from fmu.variables import OUTPUTS, value_reference
    path, steps = sys.argv[1], int(sys.argv[2])
    execution = CosimExecution.from_step_size(step_size=100_000_000)  # 0.1 s in ns
    index = execution.add_local_slave(CosimLocalSlave(fmu_path=path, instance_name="plant"))
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    execution.real_initial_value(index, value_reference("steering_cmd"), 0.15)
    execution.real_initial_value(index, value_reference("speed_cmd"), 6.0)
    execution.integer_initial_value(index, value_reference("seed"), 17)
    # libcosim ignores FMI 2.0 Enumeration variables ("variable type not supported"): the
    # setter fails, and the plant keeps vehicle_model's start value (kinematic).
    assert not execution.integer_initial_value(index, value_reference("vehicle_model"), 1)
    execution.real_initial_value(index, value_reference("tau_speed"), 0.3)
    references = [value_reference(name) for name in OUTPUTS]
    rows = []
    for _ in range(steps):
        execution.step()
        rows.append(observer.last_real_values(slave_index=index, variable_references=references))
    print("RESULT " + json.dumps(rows))
    """
)


def test_libcosim_runs_the_fmu_bit_identically_to_fmpy(fmu_paths: dict[int, Path]) -> None:
    """Same seed, same steps: libcosim (via FMI Library) and fmpy agree exactly."""
    from fmu.plant import Plant

    steps = 30
    completed = subprocess.run(
        [sys.executable, "-c", EXCHANGE, str(fmu_paths[2]), str(steps)],
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert completed.returncode == 0, completed.stderr[-2000:]
    line = next(s for s in completed.stdout.splitlines() if s.startswith("RESULT "))
    libcosim_rows = json.loads(line.removeprefix("RESULT "))
    with Plant({"seed": 17, "tau_speed": 0.3}, 2, fmu_paths[2]) as plant:
        plant.set_command(0.15, 6.0)
        fmpy_rows = []
        for _ in range(steps):
            plant.do_step(0.1)
            out = plant.outputs()
            fmpy_rows.append([out[name] for name in OUTPUTS])
    assert libcosim_rows == fmpy_rows


def test_cli_info_of_an_exported_fmu_names_token_and_binaries(
    fmu_paths: dict[int, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["fmu", "info", str(fmu_paths[3])]) == 0
    text = capsys.readouterr().out
    assert model_description.instantiation_token(3) in text and "FMI 3.0" in text
    assert "Binaries: x86_64-linux" in text and "other sources" not in text


def _foreign_fmu(path: Path) -> Path:
    xml = model_description.model_description_fmi2().replace(
        'modelName="VehiclePlant"', 'modelName="Thermostat"')  # fmt: skip
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("modelDescription.xml", xml)
    return path


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda p: (p.write_bytes(b"not a zip"), p)[1], "is not a valid FMU"),
        (lambda p: (zipfile.ZipFile(p, "w").close(), p)[1], "is not a valid FMU"),
        (_foreign_fmu, "is not the canloop plant FMU"),
        (lambda p: p.with_name("missing.fmu"), "no such FMU file"),
    ],
    ids=["corrupt", "empty-zip", "foreign", "missing"],
)
def test_cli_info_of_a_bad_fmu_is_a_one_line_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], make, message: str
) -> None:
    path = make(tmp_path / "x.fmu")
    assert main(["fmu", "info", str(path)]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and message in error, error
