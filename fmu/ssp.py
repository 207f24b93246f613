"""SSP 1.0 export (System Structure and Parameterization, Modelica Association): one archive
with the plant FMU, a SystemStructure.ssd that instantiates it as component ``plant``, and a
parameter set (.ssv) with a scenario's plant parameters bound to that component.

The controller is not an FMU, so the system has no connections: ``steering_cmd`` and
``speed_cmd`` are the system's open inputs (an importer connects its own controller, or they
hold their start values, 0). The scenario's reference trajectory rides along as the table
resource ``resources/reference.csv`` (one row per sample at Ts): it is the data a controller
connected to the plant tracks, and it is what ``canloop`` itself reads, so an exchange partner
can reproduce the bench. SSP 1.0 has no standard table component, so no importer consumes it.

Enumerations (``vehicle_model``): libcosim 0.0.6 aborts on an ``ssc:Enumeration`` connector or
an ``ssv:Enumeration`` value, Ecos 0.7 rejects the latter, and neither can set an FMI 2.0
Enumeration variable at all. So an enumeration parameter equal to the FMU's start value is
left out (the FMU applies its start value, the same thing), which keeps every kinematic
scenario loadable by both; a non-default one (the dynamic model) is written the standard way
and those two importers refuse the package loudly instead of silently running the wrong model.
"""

from __future__ import annotations

import zipfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from xml.sax.saxutils import quoteattr

from fmu import model_description
from fmu.variables import BY_NAME, VARIABLES, VEHICLE_MODELS

SSD_NAMESPACES = (
    'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
    'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"'
)
SSV_NAMESPACES = (
    'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
    'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"'
)
COMPONENT = "plant"
FMU_RESOURCE = "resources/VehiclePlant.fmu"
REFERENCE_RESOURCE = "resources/reference.csv"
_SSC_TYPES = {"Real": "Real", "Integer": "Integer", "Enumeration": "Enumeration",
              "Boolean": "Boolean"}  # fmt: skip
_ITEM_NAMES = {value: name for name, value, _ in VEHICLE_MODELS}


def _connector(name: str) -> str:
    variable = BY_NAME[name]
    kind = {"input": "input", "output": "output", "parameter": "parameter"}[variable.causality]
    if variable.kind == "Real":
        unit = f' unit="{variable.unit}"' if variable.unit else ""
        type_element = f"<ssc:Real{unit}/>"
    elif variable.kind == "Enumeration":
        type_element = f'<ssc:Enumeration name="{model_description.ENUMERATION_TYPE}"/>'
    else:
        type_element = f"<ssc:{_SSC_TYPES[variable.kind]}/>"
    return f'        <ssd:Connector name="{name}" kind="{kind}">{type_element}</ssd:Connector>'


def _parameter_value(name: str, value: float | int | bool) -> str:
    variable = BY_NAME[name]
    if variable.kind == "Boolean":
        return f'<ssv:Boolean value="{"true" if value else "false"}"/>'
    if variable.kind == "Integer":
        return f'<ssv:Integer value="{int(value)}"/>'
    if variable.kind == "Enumeration":
        return f'<ssv:Enumeration value="{_ITEM_NAMES[int(value)]}"/>'
    unit = f' unit="{variable.unit}"' if variable.unit else ""
    return f'<ssv:Real value="{float(value)!r}"{unit}/>'


def _units(indent: str) -> list[str]:
    used = sorted({v.unit for v in VARIABLES if v.unit})
    lines = [f"{indent}<ssd:Units>"]
    for unit in used:
        exponents = " ".join(f'{b}="{e}"' for b, e in model_description.UNITS[unit].items())
        lines.append(f'{indent}  <ssc:Unit name="{unit}"><ssc:BaseUnit {exponents}/></ssc:Unit>')
    lines.append(f"{indent}</ssd:Units>")
    return lines


def parameter_values(name: str, parameters: Mapping[str, float | int | bool]) -> str:
    """The .ssv file of one parameter set (every parameter the scenario sets)."""
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<ssv:ParameterSet {SSV_NAMESPACES} version="1.0" name={quoteattr(name)}>',
        "  <ssv:Parameters>",
        *[
            f"    <ssv:Parameter name={quoteattr(key)}>{_parameter_value(key, value)}"
            "</ssv:Parameter>"
            for key, value in parameters.items()
        ],
        "  </ssv:Parameters>",
        "</ssv:ParameterSet>",
        "",
    ]
    return "\n".join(lines)


def exported_parameters(parameters: Mapping[str, float | int | bool]
                        ) -> dict[str, float | int | bool]:  # fmt: skip
    """The parameters the .ssv carries: all, except enumerations equal to their start."""
    return {
        name: value for name, value in parameters.items()
        if not (BY_NAME[name].kind == "Enumeration" and int(value) == BY_NAME[name].start)
    }  # fmt: skip


def system_structure(
    name: str, description: str, stop_time: float, parameter_file: str, generated_at: str,
    parameters: Mapping[str, float | int | bool],
) -> str:
    """SystemStructure.ssd: the plant component, its connectors and parameter binding
    (enumeration connectors only where the parameter set sets them)."""
    names = [v.name for v in VARIABLES if v.kind != "Enumeration" or v.name in parameters]
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<ssd:SystemStructureDescription {SSD_NAMESPACES} version="1.0" '
        f"name={quoteattr(name)} description={quoteattr(description)} "
        f"generationTool={quoteattr(model_description.generation_tool())} "
        f'generationDateAndTime="{generated_at}">',
        f"  <ssd:System name={quoteattr(name)} description={quoteattr(description)}>",
        "    <ssd:Elements>",
        f'      <ssd:Component name="{COMPONENT}" type="application/x-fmu-sharedlibrary" '
        f'source="{FMU_RESOURCE}">',
        "        <ssd:Connectors>",
        *["  " + _connector(n) for n in names],
        "        </ssd:Connectors>",
        "        <ssd:ParameterBindings>",
        f'          <ssd:ParameterBinding source="{parameter_file}"/>',
        "        </ssd:ParameterBindings>",
        "      </ssd:Component>",
        "    </ssd:Elements>",
        "  </ssd:System>",
        *_units("  "),
        f'  <ssd:DefaultExperiment startTime="0.0" stopTime="{stop_time!r}"/>',
        "</ssd:SystemStructureDescription>",
        "",
    ]
    return "\n".join(lines)


def reference_csv(columns: Sequence[str], rows: Sequence[Sequence[float]]) -> str:
    """The reference trajectory table (full double precision)."""
    lines = [",".join(columns)]
    lines += [",".join(repr(float(value)) for value in row) for row in rows]
    return "\n".join(lines) + "\n"


def write_ssp(
    path: Path, name: str, description: str, fmu_path: Path,
    parameters: Mapping[str, float | int | bool], stop_time: float,
    reference_columns: Sequence[str], reference_rows: Sequence[Sequence[float]],
) -> Path:  # fmt: skip
    """Write the SSP archive ``path`` (a zip, SSD at its root); return ``path``."""
    parameter_file = f"resources/{name}.ssv"
    generated_at = model_description.generation_time()
    parameters = exported_parameters(parameters)
    partial = path.with_name(path.name + ".partial")
    with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("SystemStructure.ssd", system_structure(
            name, description, stop_time, parameter_file, generated_at, parameters))  # fmt: skip
        archive.writestr(parameter_file, parameter_values(name, parameters))
        archive.write(fmu_path, FMU_RESOURCE)
        archive.writestr(REFERENCE_RESOURCE, reference_csv(reference_columns, reference_rows))
    partial.replace(path)
    return path
