"""Generate the plant FMU's interface files from the one variable table in ``fmu/variables.py``:

- ``modelDescription.xml`` for FMI 2.0 and FMI 3.0 (co-simulation),
- ``buildDescription.xml`` for FMI 3.0 (the sources and how to compile them),
- ``variables.h``, the C header with the value references, start values and the token.

Names, value references, units and start values therefore cannot drift apart between the
two FMI versions and the C code.
"""

from __future__ import annotations

import hashlib
import uuid
from xml.sax.saxutils import quoteattr

from fmu.variables import VARIABLES, Variable, value_reference

MODEL_IDENTIFIER = "VehiclePlant"
MODEL_DESCRIPTION = (
    "Kinematic bicycle (Alcala et al. eq. 1) or dynamic single-track vehicle with first-order "
    "actuator filters, limits and seeded sensor/process noise"
)
GENERATION_TOOL = "canloop fmu/model_description.py"
DEFAULT_STEP_SIZE = 0.1  # s, the paper's sampling time Ts
DEFAULT_STOP_TIME = 10.0  # s

#: C sources shared by both FMI versions, then the per-version FMI plumbing.
COMMON_SOURCES: tuple[str, ...] = ("model.c", "instance.c")
VERSION_SOURCES: dict[int, str] = {2: "fmi2Functions.c", 3: "fmi3Functions.c"}

LOG_CATEGORIES: tuple[tuple[str, str], ...] = (
    ("logEvents", "Initialization, reset and FMU-state events"),
    ("logStatusError", "Errors: invalid parameters or inputs, calls in the wrong state"),
)

#: Unit name -> SI base-unit exponents (empty: no integer exponents, e.g. m/s^0.5).
UNITS: dict[str, dict[str, int]] = {
    "s": {"s": 1},
    "m": {"m": 1},
    "rad": {"rad": 1},
    "m/s": {"m": 1, "s": -1},
    "rad/s": {"rad": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "kg": {"kg": 1},
    "kg.m2": {"kg": 1, "m": 2},
    "N/rad": {"kg": 1, "m": 1, "s": -2, "rad": -1},
    "m/s0.5": {},
    "rad/s0.5": {},
    "m/s1.5": {},
}

_FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}


def _table_fingerprint() -> str:
    """Canonical text of the variable table (what the instantiation token depends on)."""
    return "\n".join(
        f"{value_reference(v.name)}|{v.name}|{v.kind}|{v.causality}|{v.start!r}|{v.unit}"
        for v in VARIABLES
    )


def instantiation_token() -> str:
    """The FMI 2.0 guid / FMI 3.0 instantiationToken: a UUID5 of the variable table."""
    digest = uuid.uuid5(uuid.NAMESPACE_URL, f"canloop:{MODEL_IDENTIFIER}:{_table_fingerprint()}")
    return "{" + str(digest) + "}"


def _format_value(variable: Variable, value: float | int | bool) -> str:
    if variable.kind == "Boolean":
        return "true" if value else "false"
    if variable.kind == "Integer":
        return str(int(value))
    return repr(float(value))


def _variability(variable: Variable) -> str:
    if variable.causality == "parameter":
        return "fixed"
    if variable.kind == "Real":
        return "continuous"
    return "discrete"


def _unit_definitions(indent: str) -> list[str]:
    used = sorted({v.unit for v in VARIABLES if v.unit} | {"s"})
    lines = [f"{indent}<UnitDefinitions>"]
    for unit in used:
        exponents = UNITS[unit]
        if exponents:
            attributes = " ".join(f'{base}="{exp}"' for base, exp in exponents.items())
            lines.append(f'{indent}  <Unit name="{unit}"><BaseUnit {attributes}/></Unit>')
        else:
            lines.append(f'{indent}  <Unit name="{unit}"/>')
    lines.append(f"{indent}</UnitDefinitions>")
    return lines


def _log_categories(indent: str) -> list[str]:
    lines = [f"{indent}<LogCategories>"]
    lines += [
        f'{indent}  <Category name="{name}" description={quoteattr(text)}/>'
        for name, text in LOG_CATEGORIES
    ]
    lines.append(f"{indent}</LogCategories>")
    return lines


def _header_attributes(fmi_version: int) -> str:
    token_name = "guid" if fmi_version == 2 else "instantiationToken"
    return (
        f'fmiVersion="{fmi_version}.0" modelName="{MODEL_IDENTIFIER}" '
        f'{token_name}="{instantiation_token()}" description={quoteattr(MODEL_DESCRIPTION)} '
        f'generationTool="{GENERATION_TOOL}" variableNamingConvention="flat"'
    )


def _outputs() -> list[Variable]:
    return [v for v in VARIABLES if v.causality == "output"]


def _variable_attributes(variable: Variable) -> list[str]:
    """name, valueReference, causality, variability, initial, description (both versions)."""
    attributes = [
        f'name="{variable.name}"',
        f'valueReference="{value_reference(variable.name)}"',
        f'causality="{variable.causality}"',
        f'variability="{_variability(variable)}"',
    ]
    if variable.causality == "parameter":
        attributes.append('initial="exact"')
    elif variable.causality == "output":
        attributes.append('initial="calculated"')
    attributes.append(f"description={quoteattr(variable.description)}")
    return attributes


def _type_attributes(variable: Variable) -> list[str]:
    """unit, min, max, start: on the type element in FMI 2.0, on the variable in FMI 3.0."""
    attributes = []
    if variable.kind == "Real" and variable.unit:
        attributes.append(f'unit="{variable.unit}"')
    for name in ("min", "max", "start"):
        value = getattr(variable, name)
        if value is not None:
            attributes.append(f'{name}="{_format_value(variable, value)}"')
    return attributes


def model_description_fmi2() -> str:
    """The FMI 2.0 co-simulation modelDescription.xml."""
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f"<fmiModelDescription {_header_attributes(2)} numberOfEventIndicators=\"0\">",
        f'  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" '
        'canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true" '
        'canSerializeFMUstate="true" canNotUseMemoryManagementFunctions="true">',
        "    <SourceFiles>",
        *[f'      <File name="{name}"/>' for name in (*COMMON_SOURCES, VERSION_SOURCES[2])],
        "    </SourceFiles>",
        "  </CoSimulation>",
        *_unit_definitions("  "),
        *_log_categories("  "),
        f'  <DefaultExperiment startTime="0.0" stopTime="{DEFAULT_STOP_TIME!r}" '
        f'stepSize="{DEFAULT_STEP_SIZE!r}"/>',
        "  <ModelVariables>",
    ]
    # No "time" variable here: it is optional in FMI 2.0 and FMI Library (used by libcosim)
    # rejects an independent variable without a start value. fmi2GetReal(vr 0) still works.
    for variable in VARIABLES:
        attributes = _variable_attributes(variable)
        type_attributes = _type_attributes(variable)
        lines.append(
            f"    <ScalarVariable {' '.join(attributes)}>"
            f"<{variable.kind} {' '.join(type_attributes)}/></ScalarVariable>".replace(" />", "/>")
        )
    lines.append("  </ModelVariables>")
    # ModelVariables index (1-based) = value reference, the table's order.
    lines += ["  <ModelStructure>", "    <Outputs>"]
    lines += [
        f'      <Unknown index="{value_reference(v.name)}" dependencies=""/>' for v in _outputs()
    ]
    lines += ["    </Outputs>", "    <InitialUnknowns>"]
    lines += [f'      <Unknown index="{value_reference(v.name)}"/>' for v in _outputs()]
    lines += ["    </InitialUnknowns>", "  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(lines)


def model_description_fmi3() -> str:
    """The FMI 3.0 co-simulation modelDescription.xml."""
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f"<fmiModelDescription {_header_attributes(3)}>",
        f'  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" '
        'canHandleVariableCommunicationStepSize="true" canGetAndSetFMUState="true" '
        'canSerializeFMUState="true" hasEventMode="false" providesIntermediateUpdate="false"/>',
        *_unit_definitions("  "),
        *_log_categories("  "),
        f'  <DefaultExperiment startTime="0.0" stopTime="{DEFAULT_STOP_TIME!r}" '
        f'stepSize="{DEFAULT_STEP_SIZE!r}"/>',
        "  <ModelVariables>",
        '    <Float64 name="time" valueReference="0" causality="independent" '
        'variability="continuous" description="Simulation time" unit="s"/>',
    ]
    for variable in VARIABLES:
        attributes = _variable_attributes(variable) + _type_attributes(variable)
        lines.append(f"    <{_FMI3_TYPES[variable.kind]} {' '.join(attributes)}/>")
    lines += ["  </ModelVariables>", "  <ModelStructure>"]
    lines += [
        f'    <Output valueReference="{value_reference(v.name)}" dependencies=""/>'
        for v in _outputs()
    ]
    lines += [
        f'    <InitialUnknown valueReference="{value_reference(v.name)}"/>' for v in _outputs()
    ]
    lines += ["  </ModelStructure>", "</fmiModelDescription>", ""]
    return "\n".join(lines)


#: Options of the FMU's own build description (GCC/Clang syntax): no FMA contraction (the
#: same results on every CPU) and hidden visibility (the sources also declare their internal
#: functions hidden, so a build without these options exports only the FMI API as well).
BUILD_COMPILER_OPTIONS = "-ffp-contract=off -fvisibility=hidden"
BUILD_DESCRIPTION = (
    "Any C99 compiler; the sources include only each other, the C standard library and the "
    "FMI headers shipped beside them. POSIX platforms link the math library libm."
)


def build_description_fmi3() -> str:
    """The FMI 3.0 sources/buildDescription.xml: everything a tool needs to compile."""
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        '<fmiBuildDescription fmiVersion="3.0">',
        f'  <BuildConfiguration modelIdentifier="{MODEL_IDENTIFIER}" '
        f"description={quoteattr(BUILD_DESCRIPTION)}>",
        f'    <SourceFileSet language="C99" compilerOptions="{BUILD_COMPILER_OPTIONS}">',
        *[f'      <SourceFile name="{name}"/>' for name in (*COMMON_SOURCES, VERSION_SOURCES[3])],
        '      <IncludeDirectory name="."/>',
        "    </SourceFileSet>",
        '    <Library name="m" external="true" description="The C math library (libm; part of '
        'the C runtime on Windows and macOS)"/>',
        "  </BuildConfiguration>",
        "</fmiBuildDescription>",
        "",
    ]
    return "\n".join(lines)


def _c_value(variable: Variable) -> str:
    if variable.kind == "Real":
        return repr(float(variable.start)) if variable.start is not None else "0.0"
    if variable.kind == "Boolean":
        return "1" if variable.start else "0"
    return str(int(variable.start)) if variable.start is not None else "0"


def _x_table(macro: str, kind: str, causality: str) -> list[str]:
    rows = [v for v in VARIABLES if v.kind == kind and v.causality == causality]
    if not rows:
        return [f"#define {macro}(X)", ""]
    lines = [f"#define {macro}(X) \\"]
    lines += [f"    X({v.name}, {_c_value(v)}) \\" for v in rows[:-1]]
    lines += [f"    X({rows[-1].name}, {_c_value(rows[-1])})", ""]
    return lines


def variables_header() -> str:
    """``variables.h``: value references, X-macro tables (name, start) and the token."""
    lines = [
        "/* Generated by fmu/model_description.py from fmu/variables.py. Do not edit. */",
        "#ifndef VARIABLES_H",
        "#define VARIABLES_H",
        "",
        f'#define MODEL_IDENTIFIER_STRING "{MODEL_IDENTIFIER}"',
        f'#define INSTANTIATION_TOKEN "{instantiation_token()}"',
        "",
        "typedef enum {",
        "    vr_time = 0,",
        *[f"    vr_{v.name} = {value_reference(v.name)}," for v in VARIABLES],
        f"    N_VALUE_REFERENCES = {len(VARIABLES) + 1}",
        "} ValueReference;",
        "",
        "/* X(name, start) tables by type and causality. */",
    ]
    for kind in ("Real", "Integer", "Boolean"):
        for causality in ("input", "output", "parameter"):
            macro = f"{kind.upper()}_{causality.upper()}S"
            lines += _x_table(macro, kind, causality)
    lines += ["#endif /* VARIABLES_H */", ""]
    return "\n".join(lines)


def generator_fingerprint() -> str:
    """Hash of everything this module generates (part of the build cache key)."""
    text = "\0".join(
        (
            model_description_fmi2(),
            model_description_fmi3(),
            build_description_fmi3(),
            variables_header(),
        )
    )
    return hashlib.sha256(text.encode()).hexdigest()
