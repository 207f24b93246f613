"""``canloop fmu``: build, describe and export the vehicle plant FMU."""

from __future__ import annotations

import argparse
import json
import shutil
import zipfile
from pathlib import Path

from core.errors import CanloopError

_VERSION_CHOICES = ("2", "3", "all")


def _versions(choice: str) -> tuple[int, ...]:
    return (2, 3) if choice == "all" else (int(choice),)


def _build(args: argparse.Namespace) -> int:
    from fmu.build import BuildError, build_fmu, cached_fmu_path, ensure_fmu

    written: list[dict[str, object]] = []
    for version in _versions(args.fmi_version):
        try:
            path = (
                build_fmu(version, cached_fmu_path(version).parent)
                if args.force
                else ensure_fmu(version)
            )
        except BuildError as error:
            raise CanloopError(str(error).splitlines()[0]) from error
        written.append({"fmi_version": version, "path": str(path)})
        if not args.json:
            print(f"FMI {version}.0: {path}")
    if args.json:
        print(json.dumps({"fmus": written}, indent=2))
    return 0


def _format_start(value: float | int | bool | None) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "true" if value else "false"
    return f"{value:g}"


def _read_fmu(path: Path) -> tuple[int, str, list[str]]:
    """(FMI version, token, binary folders) of a VehiclePlant FMU; CanloopError otherwise."""
    import fmpy

    from fmu import model_description

    if not path.is_file():
        raise CanloopError(f"{path}: no such FMU file")
    try:
        description = fmpy.read_model_description(str(path))
    except Exception as error:  # fmpy raises zip, XML and schema errors of many types
        reason = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise CanloopError(f"{path} is not a valid FMU: {reason}") from error
    if description.modelName != model_description.MODEL_IDENTIFIER:
        raise CanloopError(
            f"{path} is not the canloop plant FMU (modelName {description.modelName!r}, "
            f"expected {model_description.MODEL_IDENTIFIER!r})"
        )
    version = 2 if description.fmiVersion == "2.0" else 3
    token = description.guid if version == 2 else description.instantiationToken
    return version, token, _binary_folders(path)


def _info(args: argparse.Namespace) -> int:
    from fmu import model_description
    from fmu.variables import VARIABLES, value_reference

    version = int(args.fmi_version)
    token = model_description.instantiation_token(version)
    platforms = ""
    folders: list[str] = []
    if args.fmu is not None:
        version, token, folders = _read_fmu(Path(args.fmu))
        platforms = f"\nBinaries: {', '.join(folders) or 'none (sources only)'}"
        if token != model_description.instantiation_token(version):
            platforms += " (built from other sources than this checkout's)"
    if args.json:
        print(json.dumps({
            "model_identifier": model_description.MODEL_IDENTIFIER, "fmi_version": version,
            "guid": token, "binaries": folders,
            "description": model_description.MODEL_DESCRIPTION,
            "variables": [{"vr": value_reference(v.name), "name": v.name, "kind": v.kind,
                           "causality": v.causality, "unit": v.unit, "start": v.start,
                           "min": v.min, "max": v.max, "description": v.description}
                          for v in VARIABLES],
        }, indent=2))  # fmt: skip
        return 0
    print(
        f"{model_description.MODEL_IDENTIFIER} (FMI {version}.0 co-simulation), token {token}"
        f"{platforms}"
    )
    print(model_description.MODEL_DESCRIPTION)
    fmi3_types = {"Real": "Float64", "Integer": "Int32"}
    for causality, title in (("input", "Inputs"), ("output", "Outputs"),
                             ("parameter", "Parameters")):  # fmt: skip
        print(f"\n{title}:")
        print(f"  {'vr':>3}  {'name':<26} {'type':<11} {'unit':<6} {'start':>10}  description")
        for variable in VARIABLES:
            if variable.causality != causality:
                continue
            kind = variable.kind if version == 2 else fmi3_types.get(variable.kind, variable.kind)
            print(
                f"  {value_reference(variable.name):>3}  {variable.name:<26} {kind:<11} "
                f"{variable.unit or '-':<6} {_format_start(variable.start):>10}  "
                f"{variable.description}"
            )
    return 0


def _export(args: argparse.Namespace) -> int:
    from fmu.build import BuildError, ensure_fmu, parse_platforms

    platforms = parse_platforms(args.platforms)
    out_dir = Path(args.output)
    if out_dir.exists() and not out_dir.is_dir():
        raise CanloopError(f"{out_dir} exists and is not a directory")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise CanloopError(f"cannot create {out_dir}: {error.strerror}") from error
    written: list[dict[str, object]] = []
    for version in _versions(args.fmi_version):
        try:
            source = ensure_fmu(version, platforms)
        except BuildError as error:
            raise CanloopError(str(error).splitlines()[0]) from error
        target = out_dir / source.name
        shutil.copyfile(source, target)
        folders = ", ".join(_binary_folders(target)) or "sources only: FMI 2.0 has no such platform"
        written.append({"fmi_version": version, "path": str(target),
                        "binaries": _binary_folders(target)})  # fmt: skip
        if not args.json:
            print(f"FMI {version}.0: {target} ({folders})")
    if args.json:
        print(json.dumps({"fmus": written}, indent=2))
    return 0


def _binary_folders(fmu_path: Path) -> list[str]:
    with zipfile.ZipFile(fmu_path) as archive:
        names = {n.split("/")[1] for n in archive.namelist() if n.startswith("binaries/")}
    return sorted(names)


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``canloop fmu {build,info,export}``."""
    parser = subparsers.add_parser("fmu", help="build, describe and export the plant FMU")
    commands = parser.add_subparsers(dest="fmu_command", metavar="ACTION", required=True)

    build = commands.add_parser("build", help="compile the FMU(s) into the cache")
    build.add_argument("--fmi-version", choices=_VERSION_CHOICES, default="all")
    build.add_argument("--force", action="store_true", help="rebuild even if cached")
    build.add_argument("--json", action="store_true", help="print one JSON document")
    build.set_defaults(func=_build)

    info = commands.add_parser("info", help="list the FMU's variables and parameters")
    info.add_argument("fmu", nargs="?", help="an exported FMU to describe (default: this "
                      "checkout's model)")  # fmt: skip
    info.add_argument("--fmi-version", choices=("2", "3"), default="2",
                      help="without FMU: which version to describe")  # fmt: skip
    info.add_argument("--json", action="store_true", help="print one JSON document")
    info.set_defaults(func=_info)

    export = commands.add_parser("export", help="write the FMU(s) for other FMI tools")
    export.add_argument("-o", "--output", required=True, help="output directory")
    export.add_argument("--fmi-version", choices=_VERSION_CHOICES, default="all")
    export.add_argument("--json", action="store_true", help="print one JSON document")
    export.add_argument(
        "--platforms", default="all", metavar="all|LIST",
        help="binary platforms, comma-separated (default all: x86_64-linux, aarch64-linux, "
        "x86_64-windows, x86_64-darwin, aarch64-darwin), cross-compiled with Zig",
    )  # fmt: skip
    export.set_defaults(func=_export)
