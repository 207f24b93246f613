"""Running the exported FMU's foreign binaries on this Linux x86-64 machine: a small C host
(tests/c/fmi_host.c) cross-compiled with the FMU's own Zig toolchain, run natively, under Wine
(x86_64-windows) and under qemu-user with the Debian arm64 sysroot (aarch64-linux).

The one rule: skip with the reason when an emulator is missing, but FAIL when
CANLOOP_REQUIRE_EMULATION=1 (CI sets it), so a CI run can never pass with those tests skipped.
"""

from __future__ import annotations

import os
import re
import shutil
import struct
import subprocess
import tempfile
import warnings
from dataclasses import dataclass
from pathlib import Path

import fmpy
import pytest
from elftools.elf.elffile import ELFFile

from fmu.build import FMI_HEADER_DIR, WARNING_FLAGS, zig_executable
from fmu.variables import BY_NAME, OUTPUTS, value_reference

HOST_SOURCE = Path(__file__).parent / "c" / "fmi_host.c"
AARCH64_SYSROOT = Path("/usr/aarch64-linux-gnu")
#: Zig targets of the host per FMU platform; glibc 2.17 like the FMU.
HOST_TARGETS: dict[str, str] = {
    "x86_64-linux": "x86_64-linux-gnu.2.17",
    "aarch64-linux": "aarch64-linux-gnu.2.17",
    "x86_64-windows": "x86_64-windows-gnu",
}
#: Letters of tests/c/fmi_host.c per variable kind.
_KIND_LETTERS = {"Real": "r", "Integer": "i", "Enumeration": "e", "Boolean": "b"}


def require_emulator(reason: str | None) -> None:
    """Skip (locally) or fail (CANLOOP_REQUIRE_EMULATION=1) when ``reason`` is not None."""
    if reason is None:
        return
    if os.environ.get("CANLOOP_REQUIRE_EMULATION") == "1":
        pytest.fail(f"CANLOOP_REQUIRE_EMULATION=1 but {reason}")
    pytest.skip(reason)


def wine_missing() -> str | None:
    if shutil.which("wine") is None:
        return "wine is not installed (Debian: apt-get install wine wine64)"
    return None


def qemu_missing() -> str | None:
    if shutil.which("qemu-aarch64") is None:
        return "qemu-aarch64 is not installed (Debian: apt-get install qemu-user)"
    if not (AARCH64_SYSROOT / "lib" / "libm.so.6").is_file():
        return f"no arm64 sysroot in {AARCH64_SYSROOT} (Debian: apt-get install libc6-arm64-cross)"
    return None


def build_host(platform: str, out_dir: Path, libm: bool = False) -> Path:
    """Cross-compile the C host for ``platform`` (no libm unless asked: the FMU must bring it)."""
    target = HOST_TARGETS[platform]
    windows = "windows" in target
    output = out_dir / ("fmi_host.exe" if windows else "fmi_host")
    out_dir.mkdir(parents=True, exist_ok=True)
    command = [
        str(zig_executable()), "cc", "-target", target, "-O2", "-std=c99", *WARNING_FLAGS,
        "-I", str(FMI_HEADER_DIR), str(HOST_SOURCE), "-o", str(output),
        *(() if windows else ("-ldl",)), *(("-lm",) if libm else ()),
    ]  # fmt: skip
    subprocess.run(command, check=True, capture_output=True, text=True)
    return output


@dataclass
class Wine:
    """A private Wine prefix with a persistent wineserver (one Wine boot per session)."""

    prefix: Path

    @property
    def env(self) -> dict[str, str]:
        # Wine's error channel stays on (it goes to stderr, which a failed run shows)
        return {**os.environ, "WINEPREFIX": str(self.prefix), "WINEDEBUG": "fixme-all",
                "WINEDLLOVERRIDES": "mscoree,mshtml="}  # fmt: skip

    def run_host(self, command: list[str], steps: int) -> list[list[float]]:
        """``run_host`` under Wine, retried once if Wine itself fails: seen once in CI (exit
        code and stderr lost, Wine's messages were off), never here in 35 runs under load. The
        first failure is a warning with its exit code and Wine's errors, so a retry that hides
        a real fault of the binary still shows; a second failure fails the test."""
        try:
            return run_host(["wine", *command], steps, env=self.env)
        except AssertionError as first:
            warnings.warn(f"Wine run failed once, retried: {first}", stacklevel=2)
            return run_host(["wine", *command], steps, env=self.env)

    def start(self) -> None:
        # No pipes: Wine's background processes would inherit them (see test_fmu_platforms).
        quiet = {"stdin": subprocess.DEVNULL, "stdout": subprocess.DEVNULL,
                 "stderr": subprocess.DEVNULL}  # fmt: skip
        subprocess.run(["wineserver", "--persistent"], env=self.env, check=True, **quiet)
        subprocess.run(["wineboot", "--init"], env=self.env, check=True, timeout=300, **quiet)

    def stop(self) -> None:
        subprocess.run(["wineserver", "--kill"], env=self.env, check=False, timeout=60,
                       stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL)  # fmt: skip

    @staticmethod
    def path(path: Path) -> str:
        """The Windows path of ``path`` (Wine maps / to drive Z:)."""
        return "Z:" + str(path.resolve()).replace("/", "\\")


def host_arguments(
    fmi_version: int, library: str, token: str, steps: int, step_size: float,
    parameters: dict[str, float | int | bool],
) -> list[str]:  # fmt: skip
    """The host's command line: parameters, the two inputs and every output."""
    arguments = [str(fmi_version), library, token, str(steps), float(step_size).hex()]
    for name, value in parameters.items():
        letter = _KIND_LETTERS[BY_NAME[name].kind]
        text = float(value).hex() if letter == "r" else str(int(value))
        arguments.append(f"{letter}{value_reference(name)}={text}")
    arguments += [f"s{value_reference('steering_cmd')}", f"v{value_reference('speed_cmd')}"]
    arguments += [f"o{value_reference(name)}" for name in OUTPUTS]
    return arguments


def host_inputs(k: int) -> tuple[float, float]:
    """Steering and speed commands before step ``k``, the host's exact arithmetic."""
    return 0.2 * float(k % 40 - 20) / 20.0, 2.0 + 0.1 * float(k % 50)


def parse_host_output(text: str, steps: int) -> list[list[float]]:
    """Rows of output values (bit patterns decoded), after checking the host finished."""
    lines = text.replace("\r\n", "\n").strip().splitlines()
    assert lines and lines[-1] == "ok", text[-2000:]
    rows = []
    for k, line in enumerate(lines[:-1]):
        fields = line.split()
        assert int(fields[0]) == k
        rows.append([struct.unpack("<d", struct.pack("<Q", int(f, 16)))[0] for f in fields[1:]])
    assert len(rows) == steps
    return rows


def fmi_api(fmi_version: int) -> set[str]:
    """Every function name the standard's header declares."""
    header = (FMI_HEADER_DIR / f"fmi{fmi_version}Functions.h").read_text()
    v = fmi_version
    return set(re.findall(rf"FMI{v}_Export\s+fmi{v}\w+TYPE\s+(fmi{v}\w+);", header))


def elf_exports(path: Path) -> set[str]:
    with path.open("rb") as stream:
        symbols = ELFFile(stream).get_section_by_name(".dynsym").iter_symbols()
        return {
            s.name for s in symbols
            if s.name and s["st_shndx"] != "SHN_UNDEF"
            and s["st_info"]["bind"] in ("STB_GLOBAL", "STB_WEAK")
        }  # fmt: skip


def token_of(fmu_path: Path) -> str:
    description = fmpy.read_model_description(str(fmu_path))
    return description.guid if description.fmiVersion == "2.0" else (
        description.instantiationToken)  # fmt: skip


def run_host(command: list[str], steps: int, env: dict[str, str] | None = None
             ) -> list[list[float]]:  # fmt: skip
    """Run the host; output goes to files, not pipes: processes that Wine starts in the
    background inherit the descriptors, and a pipe would then never reach end-of-file."""
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        completed = subprocess.run(command, stdout=out, stderr=err, timeout=300, env=env,
                                   check=False)  # fmt: skip
        out.seek(0)
        err.seek(0)
        stdout, stderr = out.read().decode(), err.read().decode()
    assert completed.returncode == 0, f"exit code {completed.returncode}: {stderr[-2000:]}"
    return parse_host_output(stdout, steps)
