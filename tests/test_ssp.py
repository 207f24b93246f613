"""``canloop ssp export``: an SSP 1.0 package that passes the SSP XSDs and that libcosim and
Ecos load through their own SSP loaders, with outputs bit-identical to the fmpy run of the
same plant parameters (the importers run in child processes: both abort on bad input)."""

from __future__ import annotations

import csv
import io
import json
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import fmpy
import pytest
from emulation_support import require_emulator
from lxml import etree

from canloop.cli import main
from canloop.scenarios import load_scenario
from canloop.sim import plant_parameters, sample_count
from fmu.plant import Plant
from fmu.variables import OUTPUTS

SSP_SCHEMAS = Path(fmpy.__file__).parent / "ssp" / "schema"
STEPS = 30
STEP_SIZE = 0.1

LIBCOSIM = textwrap.dedent(
    """
    import json, sys
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    path, steps, names = sys.argv[1], int(sys.argv[2]), sys.argv[3].split(",")
    execution = CosimExecution.from_ssp_file(ssp_path=path, step_size=100_000_000)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    index = execution.slave_index_from_instance_name("plant")
    by_name = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
    references = [by_name[name] for name in names]
    rows = []
    for _ in range(steps):
        assert execution.step()
        rows.append(observer.last_real_values(slave_index=index, variable_references=references))
    print("RESULT " + json.dumps(rows))
    """
)

ECOS = textwrap.dedent(
    """
    import json, sys
    from ecospy.EcosSimulation import EcosSimulation
    path, steps, names, parameter_set = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
    names = names.split(",")
    rows = []
    with EcosSimulation(step_size=0.1, ssp_path=path) as simulation:
        simulation.init(parameter_set=parameter_set)
        for _ in range(steps):
            simulation.step(1)
            rows.append([simulation.get_real("plant::" + name) for name in names])
        simulation.terminate()
    print("RESULT " + json.dumps(rows))
    """
)


def _ecos_missing() -> str | None:
    completed = subprocess.run([sys.executable, "-c", "import ecospy.EcosSimulation"],
                               capture_output=True, text=True, check=False)  # fmt: skip
    if completed.returncode == 0:
        return None
    return f"ecospy cannot load ({completed.stderr.strip().splitlines()[-1]}; Debian: libtbb12)"


def _export(tmp_path: Path, scenario: str) -> Path:
    path = tmp_path / f"{scenario}.ssp"
    assert main(["ssp", "export", scenario, "-o", str(path), "--platforms", "x86_64-linux"]) == 0
    return path


def _importer_rows(script: str, *arguments: str) -> list[list[float]]:
    completed = subprocess.run([sys.executable, "-c", script, *arguments], capture_output=True,
                               text=True, timeout=300, check=False)  # fmt: skip
    assert completed.returncode == 0, completed.stderr[-3000:]
    line = next(s for s in completed.stdout.splitlines() if s.startswith("RESULT "))
    return json.loads(line.removeprefix("RESULT "))


def _fmpy_rows(ssp_path: Path, scenario: str, tmp_path: Path) -> list[list[float]]:
    fmu_path = tmp_path / "inside.fmu"
    with zipfile.ZipFile(ssp_path) as archive:
        fmu_path.write_bytes(archive.read("resources/VehiclePlant.fmu"))
    rows = []
    with Plant(plant_parameters(load_scenario(scenario)), 2, fmu_path) as plant:
        for _ in range(STEPS):
            plant.do_step(STEP_SIZE)  # inputs unconnected: their start values, 0
            outputs = plant.outputs()
            rows.append([outputs[name] for name in OUTPUTS])
    return rows


def test_ssp_package_passes_the_ssp_schemas_and_carries_scenario_data(tmp_path: Path) -> None:
    path = _export(tmp_path, "lane_change")
    with zipfile.ZipFile(path) as archive:
        names = set(archive.namelist())
        ssd = etree.fromstring(archive.read("SystemStructure.ssd"))
        ssv = etree.fromstring(archive.read("resources/lane_change.ssv"))
        table = list(csv.reader(io.StringIO(archive.read("resources/reference.csv").decode())))
    assert {"SystemStructure.ssd", "resources/VehiclePlant.fmu"} <= names
    for schema, document in (("SystemStructureDescription.xsd", ssd),
                             ("SystemStructureParameterValues.xsd", ssv)):  # fmt: skip
        xsd = etree.XMLSchema(etree.parse(str(SSP_SCHEMAS / schema)))
        assert xsd.validate(document), xsd.error_log
    scenario = load_scenario("lane_change")
    parameters = {p.get("name") for p in ssv.iter("{*}Parameter")}
    assert parameters == set(plant_parameters(scenario)) - {"vehicle_model"}  # start value
    assert len(table) == 1 + sample_count(scenario)
    first = scenario.build_reference().sample(0)
    assert [float(v) for v in table[1][:4]] == [first.x, first.y, first.yaw, first.speed]


def test_libcosim_runs_the_ssp_bit_identically_to_fmpy(tmp_path: Path) -> None:
    path = _export(tmp_path, "paper_offset")
    rows = _importer_rows(LIBCOSIM, str(path), str(STEPS), ",".join(OUTPUTS))
    assert rows == _fmpy_rows(path, "paper_offset", tmp_path)
    assert rows[0][OUTPUTS.index("x_true")] != 0.0  # the parameter set (x0) was applied


def test_ecos_runs_the_ssp_bit_identically_to_fmpy(tmp_path: Path) -> None:
    require_emulator(_ecos_missing())
    path = _export(tmp_path, "paper_offset")
    rows = _importer_rows(ECOS, str(path), str(STEPS), ",".join(OUTPUTS), "paper_offset")
    assert rows == _fmpy_rows(path, "paper_offset", tmp_path)


def test_dynamic_scenario_carries_the_enumeration_and_the_importers_refuse_it(
    tmp_path: Path,
) -> None:
    """Neither libcosim nor Ecos supports enumerations in SSP (see fmu/ssp.py): they must fail
    loudly, not run the kinematic model in silence."""
    path = _export(tmp_path, "high_speed_dynamic")
    with zipfile.ZipFile(path) as archive:
        ssv = archive.read("resources/high_speed_dynamic.ssv").decode()
    assert '<ssv:Parameter name="vehicle_model"><ssv:Enumeration value="dynamic"/>' in ssv
    libcosim = subprocess.run([sys.executable, "-c", LIBCOSIM, str(path), "1", "x"],
                              capture_output=True, text=True, timeout=300, check=False)  # fmt: skip
    assert libcosim.returncode != 0 and "Enumeration" in libcosim.stderr
    if _ecos_missing() is None:
        ecos = subprocess.run([sys.executable, "-c", ECOS, str(path), "1", "x",
                               "high_speed_dynamic"], capture_output=True, text=True,
                              timeout=300, check=False)  # fmt: skip
        assert ecos.returncode != 0 and "ssv:Parameter" in ecos.stderr


def test_ssp_export_of_an_unknown_scenario_is_a_one_line_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["ssp", "export", "no_such_scenario", "-o", str(tmp_path / "x.ssp")]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "unknown scenario 'no_such_scenario'" in error


@pytest.mark.parametrize("target", ["missing/x.ssp", "."])
def test_ssp_export_to_a_bad_path_is_a_one_line_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], target: str
) -> None:
    assert main(["ssp", "export", "paper", "-o", str(tmp_path / target)]) == 2
    error = capsys.readouterr().err
    assert (error.count("\n") == 1 and "cannot write" in error) or "is a directory" in error
