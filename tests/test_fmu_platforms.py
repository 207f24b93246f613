"""The exchange FMUs: every platform folder, only the FMI API exported, the glibc 2.17
baseline, and the Windows and aarch64 binaries run by a C host under Wine and qemu-user with
the Linux run's outputs.

Tolerance of the emulated runs: the FMU's own arithmetic is IEEE binary64 without FMA
contraction on every platform, but exp/log/sin/cos/tan come from each platform's C runtime
(glibc's x86-64 and aarch64 builds, the MinGW-w64 libm linked into the DLL), which may round
differently in the last bit. Those 1-ulp differences propagate through the RK4 steps, so the
runs agree to ``RELATIVE_TOLERANCE`` (measured: < 1e-14 over 100 steps), not bit for bit.
The FMI 2.0 and FMI 3.0 binaries of one platform, and the Zig and the gcc build on Linux, are
bit-identical.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from pathlib import Path

import fmpy
import pytest
from elftools.elf.elffile import ELFFile
from emulation_support import (
    AARCH64_SYSROOT,
    Wine,
    build_host,
    elf_exports,
    fmi_api,
    host_arguments,
    host_inputs,
    qemu_missing,
    require_emulator,
    run_host,
    token_of,
    wine_missing,
)

from canloop.cli import main
from fmu import build
from fmu.plant import Plant
from fmu.variables import OUTPUTS

RELATIVE_TOLERANCE = 1e-12
STEPS = 100
STEP_SIZE = 0.1
PARAMETERS: dict[str, float | int | bool] = {"seed": 17, "vehicle_model": 1, "mass": 700.0}
FMI2_FOLDERS = ("darwin64", "linux64", "win64")
#: Symbols every Mach-O dylib defines (the linker adds them), besides the FMI API.
MACHO_LINKER_SYMBOLS = {"_mh_dylib_header", "__dso_handle"}


def binary_path(unzip_dir: Path, folder: str) -> Path:
    return next((unzip_dir / "binaries" / folder).glob("VehiclePlant.*"))


def elf_needed_versions(path: Path) -> tuple[set[str], set[str]]:
    """(needed libraries, needed symbol versions) of an ELF shared object."""
    with path.open("rb") as stream:
        elf = ELFFile(stream)
        libraries = {tag.needed for tag in elf.get_section_by_name(".dynamic").iter_tags()
                     if tag.entry.d_tag == "DT_NEEDED"}  # fmt: skip
        versions = {
            aux.name
            for _, auxiliaries in elf.get_section_by_name(".gnu.version_r").iter_versions()
            for aux in auxiliaries
        }
    return libraries, versions


def pe_exports(path: Path) -> set[str]:
    import pefile

    pe = pefile.PE(str(path), fast_load=True)
    pe.parse_data_directories(directories=[pefile.DIRECTORY_ENTRY["IMAGE_DIRECTORY_ENTRY_EXPORT"]])
    return {symbol.name.decode() for symbol in pe.DIRECTORY_ENTRY_EXPORT.symbols}


def macho_exports(path: Path) -> list[tuple[int, set[str]]]:
    """(cpu type, exported names without the leading underscore) per slice."""
    from macholib.MachO import MachO
    from macholib.SymbolTable import SymbolTable

    macho = MachO(str(path))
    slices = []
    for header in macho.headers:
        names = {name.decode()[1:] for _, name in SymbolTable(macho, header).extdefsyms}
        slices.append((header.header.cputype, names - MACHO_LINKER_SYMBOLS))
    return slices


# ------------------------------------------------------------------ contents and symbols


def test_every_platform_folder_is_shipped(exchange_dirs: dict[int, Path]) -> None:
    folders = {v: sorted(p.name for p in (d / "binaries").iterdir()) for v, d in
               exchange_dirs.items()}  # fmt: skip
    assert folders[2] == list(FMI2_FOLDERS)
    assert folders[3] == sorted(build.ALL_PLATFORMS)


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_only_the_fmi_api_is_exported_on_every_platform(
    exchange_dirs: dict[int, Path], fmi_version: int
) -> None:
    api = fmi_api(fmi_version)
    assert len(api) == (44 if fmi_version == 2 else 75)
    unzip_dir = exchange_dirs[fmi_version]
    folders = FMI2_FOLDERS if fmi_version == 2 else build.ALL_PLATFORMS
    for folder in folders:
        path = binary_path(unzip_dir, folder)
        if path.suffix == ".so":
            assert elf_exports(path) == api, folder
        elif path.suffix == ".dll":
            assert pe_exports(path) == api, folder
        else:
            slices = macho_exports(path)
            expected_cpus = {0x01000007, 0x0100000C} if folder == "darwin64" else (
                {0x01000007} if folder.startswith("x86_64") else {0x0100000C})  # fmt: skip
            assert {cpu for cpu, _ in slices} == expected_cpus, folder
            for _, names in slices:
                assert names == api, folder


@pytest.mark.parametrize("folder", ["x86_64-linux", "aarch64-linux"])
def test_linux_binaries_need_nothing_newer_than_glibc_2_17(
    exchange_dirs: dict[int, Path], folder: str
) -> None:
    libraries, versions = elf_needed_versions(binary_path(exchange_dirs[3], folder))
    assert "libm.so.6" in libraries and "libc.so.6" in libraries
    glibc = [tuple(int(p) for p in v.removeprefix("GLIBC_").split(".")) for v in versions
             if v.startswith("GLIBC_")]  # fmt: skip
    assert glibc and max(glibc) <= (2, 17), sorted(versions)


def test_fmi2_linux_binary_has_the_same_baseline(exchange_dirs: dict[int, Path]) -> None:
    _, versions = elf_needed_versions(binary_path(exchange_dirs[2], "linux64"))
    assert all(tuple(int(p) for p in v[6:].split(".")) <= (2, 17) for v in versions)


# ------------------------------------------------------------------ CLI


def test_cli_export_writes_every_platform(
    tmp_path: Path, exchange_fmus: dict[int, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["fmu", "export", "-o", str(tmp_path)]) == 0
    for path in exchange_fmus.values():
        assert (tmp_path / path.name).read_bytes() == path.read_bytes()
    assert "aarch64-linux" in capsys.readouterr().out


def test_cli_export_of_some_platforms(tmp_path: Path) -> None:
    assert main(["fmu", "export", "-o", str(tmp_path), "--fmi-version", "2",
                 "--platforms", "x86_64-windows,x86_64-linux"]) == 0  # fmt: skip
    description = fmpy.read_model_description(str(tmp_path / "VehiclePlant.fmu"))
    assert description.fmiVersion == "2.0"
    import zipfile

    names = zipfile.ZipFile(tmp_path / "VehiclePlant.fmu").namelist()
    assert sorted({n.split("/")[1] for n in names if n.startswith("binaries/")}) == [
        "linux64", "win64"]  # fmt: skip


@pytest.mark.parametrize("platforms", ["x86_64-windows,win32", "", "all,x86_64-linux"])
def test_cli_export_of_an_unknown_platform_is_a_one_line_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], platforms: str
) -> None:
    assert main(["fmu", "export", "-o", str(tmp_path), "--platforms", platforms]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "unknown platform" in error and "x86_64-darwin" in error


def test_cli_export_without_the_cross_compiler_is_a_one_line_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("CANLOOP_CACHE_DIR", str(tmp_path / "cache"))  # nothing cached
    monkeypatch.setitem(sys.modules, "ziglang", None)  # import ziglang raises ImportError
    assert main(["fmu", "export", "-o", str(tmp_path / "out")]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "pip install ziglang" in error


# ------------------------------------------------------------------ runs under emulation


@pytest.fixture(scope="module")
def hosts(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The C host for each platform that can run here (natively or emulated)."""
    root = tmp_path_factory.mktemp("hosts")
    return {platform: build_host(platform, root / platform)
            for platform in ("x86_64-linux", "aarch64-linux", "x86_64-windows")}  # fmt: skip


@pytest.fixture(scope="module")
def wine(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Wine]:
    """One Wine prefix and wineserver for the whole module (the first boot is slow)."""
    require_emulator(wine_missing())
    wine = Wine(tmp_path_factory.mktemp("wineprefix"))
    wine.start()
    yield wine
    wine.stop()


def _native_run(hosts: dict[str, Path], exchange: dict[int, Path], unzip: dict[int, Path],
                fmi_version: int) -> list[list[float]]:  # fmt: skip
    folder = "linux64" if fmi_version == 2 else "x86_64-linux"
    library = str(binary_path(unzip[fmi_version], folder))
    arguments = host_arguments(fmi_version, library, token_of(exchange[fmi_version]), STEPS,
                               STEP_SIZE, PARAMETERS)  # fmt: skip
    return run_host([str(hosts["x86_64-linux"]), *arguments], STEPS)


def assert_close(rows: list[list[float]], reference: list[list[float]]) -> None:
    assert len(rows) == len(reference)
    for k, (row, expected) in enumerate(zip(rows, reference, strict=True)):
        for name, value, want in zip(OUTPUTS, row, expected, strict=True):
            assert abs(value - want) <= RELATIVE_TOLERANCE * max(1.0, abs(want)), (k, name)


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_native_c_host_reproduces_the_fmpy_run_bit_for_bit(
    hosts: dict[str, Path], exchange_fmus: dict[int, Path], exchange_dirs: dict[int, Path],
    fmi_version: int,
) -> None:  # fmt: skip
    host_rows = _native_run(hosts, exchange_fmus, exchange_dirs, fmi_version)
    fmpy_rows = []
    with Plant(PARAMETERS, fmi_version, exchange_fmus[fmi_version]) as plant:
        for k in range(STEPS):
            plant.set_command(*host_inputs(k))
            plant.do_step(STEP_SIZE)
            outputs = plant.outputs()
            fmpy_rows.append([outputs[name] for name in OUTPUTS])
    assert host_rows == fmpy_rows


def test_fmi2_and_fmi3_binaries_agree_bit_for_bit(
    hosts: dict[str, Path], exchange_fmus: dict[int, Path], exchange_dirs: dict[int, Path]
) -> None:
    assert _native_run(hosts, exchange_fmus, exchange_dirs, 2) == _native_run(
        hosts, exchange_fmus, exchange_dirs, 3)  # fmt: skip


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_windows_binary_under_wine_matches_linux(
    hosts: dict[str, Path], exchange_fmus: dict[int, Path], exchange_dirs: dict[int, Path],
    wine: Wine, fmi_version: int,
) -> None:  # fmt: skip
    folder = "win64" if fmi_version == 2 else "x86_64-windows"
    library = Wine.path(binary_path(exchange_dirs[fmi_version], folder))
    arguments = host_arguments(fmi_version, library, token_of(exchange_fmus[fmi_version]), STEPS,
                               STEP_SIZE, PARAMETERS)  # fmt: skip
    rows = wine.run_host([str(hosts["x86_64-windows"]), *arguments], STEPS)
    assert_close(rows, _native_run(hosts, exchange_fmus, exchange_dirs, fmi_version))


@pytest.mark.parametrize("fmi_version", [3])
def test_aarch64_binary_under_qemu_matches_linux(
    hosts: dict[str, Path], exchange_fmus: dict[int, Path], exchange_dirs: dict[int, Path],
    fmi_version: int,
) -> None:  # fmt: skip
    require_emulator(qemu_missing())
    library = str(binary_path(exchange_dirs[fmi_version], "aarch64-linux"))
    arguments = host_arguments(fmi_version, library, token_of(exchange_fmus[fmi_version]), STEPS,
                               STEP_SIZE, PARAMETERS)  # fmt: skip
    command = ["qemu-aarch64", "-L", str(AARCH64_SYSROOT), str(hosts["aarch64-linux"])]
    rows = run_host([*command, *arguments], STEPS)
    assert_close(rows, _native_run(hosts, exchange_fmus, exchange_dirs, fmi_version))
