"""``canloop ssp export``: a scenario's plant as an SSP 1.0 package (see ``fmu/ssp.py``)."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from core.errors import CanloopError


def _export(args: argparse.Namespace) -> int:
    from canloop.scenarios import load_scenario
    from canloop.sim import plant_parameters, sample_count
    from core.types import ReferenceSample
    from fmu.build import BuildError, ensure_fmu, parse_platforms
    from fmu.ssp import write_ssp

    platforms = parse_platforms(args.platforms)
    scenario = load_scenario(args.scenario)
    output = Path(args.output)
    if output.is_dir():
        raise CanloopError(f"{output} is a directory; give the .ssp file to write")
    if not output.parent.is_dir():
        raise CanloopError(f"cannot write {output}: directory {output.parent} does not exist")
    parameters = plant_parameters(scenario)
    trajectory = scenario.build_reference()
    count = sample_count(scenario)
    columns = [field.name for field in dataclasses.fields(ReferenceSample)]
    rows = [[getattr(trajectory.sample(k), name) for name in columns] for k in range(count)]
    try:
        fmu_path = ensure_fmu(2, platforms)
    except BuildError as error:
        raise CanloopError(str(error).splitlines()[0]) from error
    try:
        write_ssp(output, scenario.name, scenario.description or scenario.name, fmu_path,
                  parameters, count * scenario.ts, columns, rows)  # fmt: skip
    except OSError as error:
        raise CanloopError(f"cannot write {output}: {error.strerror}") from error
    print(f"{output}: scenario {scenario.name}, {len(parameters)} plant parameters, "
          f"{count} reference samples at Ts = {scenario.ts:g} s")  # fmt: skip
    return 0


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``canloop ssp export``."""
    parser = subparsers.add_parser("ssp", help="export a scenario's plant as an SSP 1.0 package")
    commands = parser.add_subparsers(dest="ssp_command", metavar="ACTION", required=True)
    export = commands.add_parser(
        "export", help="write SCENARIO's plant FMU, parameter set and reference as X.ssp"
    )
    export.add_argument("scenario", help="a bundled scenario name or a .toml path")
    export.add_argument("-o", "--output", required=True, help="the .ssp file to write")
    export.add_argument(
        "--platforms", default="all", metavar="all|LIST",
        help="binary platforms of the FMU inside (see canloop fmu export)",
    )  # fmt: skip
    export.set_defaults(func=_export)
