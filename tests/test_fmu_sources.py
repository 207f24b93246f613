"""Sources that build anywhere: the zip's own sources/ alone rebuild the FMU with a plain C
compiler (FMI 2.0: ``cc -shared sources/*.c -lm``; FMI 3.0: exactly what buildDescription.xml
lists) and with fmpy's CMake build; the result runs in a pure C host that does not link libm,
bit-identically to the shipped x86_64 binary (same IEEE operations, no FMA on x86-64)."""

from __future__ import annotations

import shutil
import subprocess
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest
from emulation_support import (
    HOST_SOURCE,
    elf_exports,
    fmi_api,
    host_arguments,
    run_host,
    token_of,
)

from fmu import build
from fmu.plant import Plant
from fmu.variables import OUTPUTS

STEPS = 40
STEP_SIZE = 0.1
PARAMETERS: dict[str, float | int | bool] = {"seed": 5, "vehicle_model": 1}
COMPILER = shutil.which("cc") or shutil.which("gcc")
pytestmark = pytest.mark.skipif(COMPILER is None, reason="no system C compiler (cc)")


def _sources_only(fmu_path: Path, target: Path) -> Path:
    """Only sources/ of the FMU, nothing else from the repository."""
    with zipfile.ZipFile(fmu_path) as archive:
        for name in archive.namelist():
            if name.startswith("sources/"):
                archive.extract(name, target)
    return target / "sources"


@pytest.fixture(scope="module")
def plain_host(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The C host built with the system compiler, without libm."""
    output = tmp_path_factory.mktemp("plain-host") / "fmi_host"
    subprocess.run([str(COMPILER), "-std=c99", "-O2", "-I", str(build.FMI_HEADER_DIR),
                    str(HOST_SOURCE), "-ldl", "-o", str(output)], check=True)  # fmt: skip
    return output


def _host_rows(host: Path, fmu_path: Path, library: Path, fmi_version: int) -> list[list[float]]:
    arguments = host_arguments(fmi_version, str(library), token_of(fmu_path), STEPS, STEP_SIZE,
                               PARAMETERS)  # fmt: skip
    return run_host([str(host), *arguments], STEPS)


def _shipped(unzip_dir: Path, fmi_version: int) -> Path:
    folder = "linux64" if fmi_version == 2 else "x86_64-linux"
    return unzip_dir / "binaries" / folder / "VehiclePlant.so"


def test_fmi2_sources_build_with_plain_cc_and_run_in_a_pure_c_host(
    exchange_fmus: dict[int, Path], exchange_dirs: dict[int, Path], plain_host: Path,
    tmp_path: Path,
) -> None:  # fmt: skip
    sources = _sources_only(exchange_fmus[2], tmp_path)
    library = tmp_path / "VehiclePlant.so"
    command = f"{COMPILER} -shared -fPIC sources/*.c -lm -o {library}"
    subprocess.run(command, shell=True, cwd=tmp_path, check=True)
    assert sources.is_dir()
    assert elf_exports(library) == fmi_api(2)  # no -fvisibility flag: the sources hide the rest
    rows = _host_rows(plain_host, exchange_fmus[2], library, 2)
    assert rows == _host_rows(plain_host, exchange_fmus[2], _shipped(exchange_dirs[2], 2), 2)


def test_fmi2_rebuild_without_libm_fails_to_load_in_the_pure_c_host(
    exchange_fmus: dict[int, Path], plain_host: Path, tmp_path: Path
) -> None:
    """The check above can fail: without -lm the host cannot resolve the math functions."""
    _sources_only(exchange_fmus[2], tmp_path)
    library = tmp_path / "VehiclePlant.so"
    subprocess.run(f"{COMPILER} -shared -fPIC sources/*.c -o {library}", shell=True,
                   cwd=tmp_path, check=True)  # fmt: skip
    arguments = host_arguments(2, str(library), token_of(exchange_fmus[2]), 1, 0.1, {})
    completed = subprocess.run([str(plain_host), *arguments], capture_output=True, text=True,
                               check=False)  # fmt: skip
    assert completed.returncode == 1 and "undefined symbol" in completed.stderr


def test_fmi3_sources_build_from_the_build_description_alone(
    exchange_fmus: dict[int, Path], exchange_dirs: dict[int, Path], plain_host: Path,
    tmp_path: Path,
) -> None:  # fmt: skip
    sources = _sources_only(exchange_fmus[3], tmp_path)
    configuration = ET.parse(sources / "buildDescription.xml").getroot().find(
        "BuildConfiguration")  # fmt: skip
    assert configuration is not None
    file_set = configuration.find("SourceFileSet")
    assert file_set is not None and file_set.get("language") == "C99"
    command = [str(COMPILER), "-shared", "-fPIC", "-std=c99",
               *file_set.get("compilerOptions", "").split()]  # fmt: skip
    command += [f"-I{sources / d.get('name', '')}" for d in file_set.iter("IncludeDirectory")]
    command += [str(sources / f.get("name", "")) for f in file_set.iter("SourceFile")]
    library = tmp_path / "VehiclePlant.so"
    command += ["-o", str(library)]
    command += [f"-l{lib.get('name')}" for lib in configuration.iter("Library")]
    subprocess.run(command, check=True)
    assert elf_exports(library) == fmi_api(3)
    rows = _host_rows(plain_host, exchange_fmus[3], library, 3)
    assert rows == _host_rows(plain_host, exchange_fmus[3], _shipped(exchange_dirs[3], 3), 3)


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_fmpy_builds_the_sources_with_its_own_cmake_project(
    exchange_fmus: dict[int, Path], tmp_path: Path, fmi_version: int
) -> None:
    """fmpy's build (no canloop options) compiles the shipped sources; fmpy runs the result."""
    from fmpy.build import build_platform_binary

    unzip_dir = tmp_path / "fmu"
    with zipfile.ZipFile(exchange_fmus[fmi_version]) as archive:
        archive.extractall(unzip_dir)
    shutil.rmtree(unzip_dir / "binaries")
    (tmp_path / "build").mkdir()
    with build._cmake_on_path(), build._output_to(tmp_path / "cmake.log"):
        build_platform_binary(unzip_dir, tmp_path / "build")
    rebuilt = tmp_path / "rebuilt.fmu"
    shutil.make_archive(str(rebuilt.with_suffix("")), "zip", unzip_dir)
    rebuilt = rebuilt.with_suffix(".zip").rename(rebuilt)

    def run(path: Path) -> list[list[float]]:
        rows = []
        with Plant(PARAMETERS, fmi_version, path) as plant:
            plant.set_command(0.1, 5.0)
            for _ in range(STEPS):
                plant.do_step(STEP_SIZE)
                rows.append([plant.outputs()[name] for name in OUTPUTS])
        return rows

    assert run(rebuilt) == run(exchange_fmus[fmi_version])
