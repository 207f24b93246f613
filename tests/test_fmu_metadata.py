"""Metadata, documentation, token and a model description that tells the truth: XSD-valid,
declared bounds equal to what the FMU enforces, units with base units, the VehicleModel
enumeration; checked by fmpy validate and fmutool -check (fmu-manipulation-toolbox)."""

from __future__ import annotations

import dataclasses
import math
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy
import pytest
from lxml import etree

from fmu import model_description
from fmu.plant import Plant, PlantError
from fmu.variables import BY_NAME, PARAMETERS, VARIABLES, VEHICLE_MODELS

SCHEMA_DIR = Path(fmpy.__file__).parent / "schema"
SCHEMAS = {2: SCHEMA_DIR / "fmi2" / "fmi2ModelDescription.xsd",
           3: SCHEMA_DIR / "fmi3" / "fmi3ModelDescription.xsd"}  # fmt: skip
BIN = Path(sys.executable).parent


def _xml(fmu_path: Path, name: str = "modelDescription.xml") -> etree._Element:
    with zipfile.ZipFile(fmu_path) as archive:
        return etree.fromstring(archive.read(name))


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_model_description_passes_the_fmi_xsd(exchange_fmus: dict[int, Path],
                                               fmi_version: int) -> None:  # fmt: skip
    schema = etree.XMLSchema(etree.parse(str(SCHEMAS[fmi_version])))
    document = _xml(exchange_fmus[fmi_version])
    assert schema.validate(document), schema.error_log


def test_build_description_passes_the_fmi3_xsd(exchange_fmus: dict[int, Path]) -> None:
    schema = etree.XMLSchema(etree.parse(str(SCHEMA_DIR / "fmi3" / "fmi3BuildDescription.xsd")))
    document = _xml(exchange_fmus[3], "sources/buildDescription.xml")
    assert schema.validate(document), schema.error_log
    assert document.find("BuildConfiguration/Library").get("name") == "m"


def test_an_invalid_model_description_fails_the_xsd_check() -> None:
    """The check above can fail: a misspelt attribute is rejected."""
    schema = etree.XMLSchema(etree.parse(str(SCHEMAS[2])))
    text = model_description.model_description_fmi2().replace("causality=", "causalty=", 1)
    assert not schema.validate(etree.fromstring(text.encode()))


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_metadata(exchange_fmus: dict[int, Path], fmi_version: int) -> None:
    description = fmpy.read_model_description(str(exchange_fmus[fmi_version]))
    assert description.author == "canloop contributors"
    assert description.version == model_description.package_version() != "0+unknown"
    assert description.copyright.startswith("Copyright")
    assert description.license.startswith("MIT")
    assert description.generationTool.startswith("canloop ")
    assert description.generationDateAndTime.endswith("Z")
    assert "bicycle" in description.description


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_documentation_lists_variables_units_equations_noise_and_licence(
    exchange_fmus: dict[int, Path], fmi_version: int
) -> None:
    with zipfile.ZipFile(exchange_fmus[fmi_version]) as archive:
        html = archive.read("documentation/index.html").decode()
        licence = archive.read("documentation/licenses/LICENSE.txt").decode()
    assert "MIT License" in licence
    for heading in ("Model equations", "Noise model", "Variables", "License"):
        assert f"<h2>{heading}</h2>" in html
    for variable in VARIABLES:
        assert f"<code>{variable.name}</code>" in html
    assert "<td>kg.m2</td>" in html and "1.5707963267948963" in html
    assert model_description.instantiation_token(fmi_version) in html


def test_tokens_differ_between_versions_and_match_the_model_descriptions(
    exchange_fmus: dict[int, Path],
) -> None:
    two, three = (model_description.instantiation_token(v) for v in (2, 3))
    assert two != three
    assert fmpy.read_model_description(str(exchange_fmus[2])).guid == two
    assert fmpy.read_model_description(str(exchange_fmus[3])).instantiationToken == three


def test_token_changes_with_the_sources_and_with_the_variable_table(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    before = model_description.instantiation_token(2)
    copy = tmp_path / "src"
    shutil.copytree(model_description.SOURCE_DIR, copy)
    (copy / "model.c").write_text((copy / "model.c").read_text() + "\n/* changed */\n")
    monkeypatch.setattr(model_description, "SOURCE_DIR", copy)
    assert model_description.instantiation_token(2) != before
    monkeypatch.undo()
    changed = tuple(dataclasses.replace(v, start=700.0) if v.name == "mass" else v
                    for v in VARIABLES)  # fmt: skip
    monkeypatch.setattr(model_description, "VARIABLES", changed)
    assert model_description.instantiation_token(2) != before


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_every_unit_has_a_base_unit_and_angles_display_in_degrees(
    exchange_fmus: dict[int, Path], fmi_version: int
) -> None:
    root = _xml(exchange_fmus[fmi_version])
    units = {unit.get("name"): unit for unit in root.iter("Unit")}
    for name, unit in units.items():
        assert unit.find("BaseUnit") is not None and len(unit.find("BaseUnit").attrib) > 0, name
    assert units["rad"].find("DisplayUnit").get("name") == "deg"
    description = fmpy.read_model_description(str(exchange_fmus[fmi_version]))
    for variable in description.modelVariables:
        if variable.unit:
            assert variable.unit in units, variable.name
        if variable.unit == "rad":
            assert variable.displayUnit == "deg", variable.name
    assert not [u for u in units if "0.5" in u or "1.5" in u]


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_vehicle_model_is_an_enumeration(exchange_fmus: dict[int, Path], fmi_version: int
                                         ) -> None:  # fmt: skip
    description = fmpy.read_model_description(str(exchange_fmus[fmi_version]))
    variable = next(v for v in description.modelVariables if v.name == "vehicle_model")
    assert variable.type == "Enumeration" and variable.causality == "parameter"
    assert variable.declaredType.name == "VehicleModel"
    items = [(item.name, int(item.value)) for item in variable.declaredType.items]
    assert items == [(name, value) for name, value, _ in VEHICLE_MODELS]
    assert "model" not in {v.name for v in description.modelVariables}


def test_fmi3_declares_the_fixed_internal_step(exchange_fmus: dict[int, Path]) -> None:
    co_simulation = _xml(exchange_fmus[3]).find("CoSimulation")
    assert float(co_simulation.get("fixedInternalStepSize")) == BY_NAME["integration_step"].start


#: Companion settings so that a parameter at its declared bound passes the relational checks.
COMPANIONS: dict[str, dict[str, float]] = {
    "steering0": {"steering_max": math.nextafter(0.5 * math.pi, 0.0)},
    "blend_speed_high": {"blend_speed_low": math.nextafter(0.0, 1.0)},
}
#: Bounds that cannot be reached alone: a + b = l ties the three geometry parameters.
GEOMETRY = ("wheelbase", "cog_to_front", "cog_to_rear")


def _bounded_parameters() -> list[tuple[str, str]]:
    return [(name, side) for name in PARAMETERS for side in ("min", "max")
            if getattr(BY_NAME[name], side) is not None]  # fmt: skip


@pytest.mark.parametrize(("name", "side"), _bounded_parameters())
@pytest.mark.parametrize("vehicle_model", [0, 1])
def test_declared_bounds_are_exactly_what_the_fmu_enforces(
    fmu_paths: dict[int, Path], name: str, side: str, vehicle_model: int
) -> None:
    """Just outside a declared bound the FMU rejects the value, at the bound it accepts it,
    whichever vehicle model is chosen (the unused model's parameters are checked too)."""
    variable = BY_NAME[name]
    bound = getattr(variable, side)
    base = {"vehicle_model": vehicle_model} if name != "vehicle_model" else {}
    if variable.kind == "Enumeration":
        outside: float = bound - 1 if side == "min" else bound + 1
    else:
        outside = math.nextafter(bound, -math.inf if side == "min" else math.inf)
    with pytest.raises(PlantError, match=name):
        Plant({**base, name: outside}, 2, fmu_paths[2]).close()
    if name in GEOMETRY:
        return
    Plant({**base, **COMPANIONS.get(name, {}), name: bound}, 2, fmu_paths[2]).close()


def test_mass_minus_one_is_rejected_with_the_kinematic_model(fmu_paths: dict[int, Path]) -> None:
    for version in (2, 3):
        with pytest.raises(PlantError, match="mass"):
            Plant({"vehicle_model": 0, "mass": -1.0}, version, fmu_paths[version]).close()


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_fmpy_validate_and_fmutool_check_pass(exchange_fmus: dict[int, Path],
                                              fmi_version: int) -> None:  # fmt: skip
    path = str(exchange_fmus[fmi_version])
    validate = subprocess.run([str(BIN / "fmpy"), "validate", path], capture_output=True,
                              text=True, check=False)  # fmt: skip
    assert validate.returncode == 0 and "No problems found" in validate.stdout
    check = subprocess.run([str(BIN / "fmutool"), "-input", path, "-check"],
                           capture_output=True, text=True, check=False)  # fmt: skip
    output = check.stdout + check.stderr
    assert check.returncode == 0, output
    assert f"seems to be compliant with FMI-{fmi_version}.0" in output, output
    assert f"No semantic error against the FMI-{fmi_version} standard" in output, output
