"""Build the VehiclePlant FMUs (FMI 2.0 and FMI 3.0 co-simulation) from ``fmu/src``.

The FMU directory (modelDescription.xml, sources/, FMI 3.0 buildDescription.xml) is staged,
compiled by ``fmpy.build.build_platform_binary`` (CMake + the system C compiler) and zipped.
``ensure_fmu`` caches the result by a hash of the sources, the generator and the build flags
in ``$CANLOOP_CACHE_DIR`` (default ``~/.cache/canloop``).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import sys
import tempfile
import zipfile
from collections.abc import Iterator
from pathlib import Path

import fmpy
from fmpy.build import build_platform_binary

from core.errors import CanloopError
from fmu import model_description

SOURCE_DIR = Path(__file__).resolve().parent / "src"
FMI_VERSIONS: tuple[int, ...] = (2, 3)
FMU_NAMES: dict[int, str] = {2: "VehiclePlant.fmu", 3: "VehiclePlant_fmi3.fmu"}
HEADERS: tuple[str, ...] = ("config.h", "model.h", "instance.h")
GENERATED_HEADER = "variables.h"

#: Strict, warning-free build; only the FMI API is exported; no FMA contraction, so results do
#: not depend on the CPU's instruction set. FMI3_OVERRIDE_FUNCTION_PREFIX: plain fmi3 names.
C_FLAGS = (
    "-Wall -Wextra -Wpedantic -Werror -fvisibility=hidden -ffp-contract=off "
    "-DFMI3_OVERRIDE_FUNCTION_PREFIX"
)
CMAKE_OPTIONS: dict[str, str] = {
    "CMAKE_C_FLAGS": C_FLAGS,
    "CMAKE_C_STANDARD": "99",  # FMI 3.0 sets it from buildDescription.xml; FMI 2.0 from here
    "CMAKE_C_STANDARD_LIBRARIES": "-lm",  # fmpy's CMakeLists does not link libm
}
_ZIP_DATE = (2024, 1, 1, 0, 0, 0)  # fixed timestamps: identical sources give identical zips


class BuildError(CanloopError):
    """The FMU could not be compiled (the message names the file with the compiler output)."""


def _check_version(fmi_version: int) -> None:
    if fmi_version not in FMI_VERSIONS:
        raise ValueError(f"fmi_version must be 2 or 3, got {fmi_version!r}")


def _sources(fmi_version: int) -> tuple[str, ...]:
    return (*model_description.COMMON_SOURCES, model_description.VERSION_SOURCES[fmi_version])


def source_hash(fmi_version: int) -> str:
    """Hash of everything that determines the built FMU (the cache key)."""
    _check_version(fmi_version)
    digest = hashlib.sha256()
    for path in sorted(SOURCE_DIR.glob("*.[ch]")):
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    for module in (model_description.__file__, __file__):
        digest.update(Path(module).read_bytes())
    digest.update(model_description.generator_fingerprint().encode())
    digest.update(f"{fmi_version}|{C_FLAGS}|{fmpy.__version__}|{fmpy.platform}".encode())
    return digest.hexdigest()


def stage_fmu(fmi_version: int, unzip_dir: Path) -> None:
    """Write the FMU's files (without the binary) into ``unzip_dir``."""
    _check_version(fmi_version)
    sources = unzip_dir / "sources"
    sources.mkdir(parents=True, exist_ok=True)
    for name in (*_sources(fmi_version), *HEADERS):
        shutil.copyfile(SOURCE_DIR / name, sources / name)
    (sources / GENERATED_HEADER).write_text(model_description.variables_header())
    if fmi_version == 2:
        xml = model_description.model_description_fmi2()
    else:
        xml = model_description.model_description_fmi3()
        (sources / "buildDescription.xml").write_text(model_description.build_description_fmi3())
    (unzip_dir / "modelDescription.xml").write_text(xml)


@contextlib.contextmanager
def _cmake_on_path() -> Iterator[None]:
    """fmpy calls ``cmake`` by name: make the PyPI cmake (next to this Python) findable."""
    old_path = os.environ.get("PATH", "")
    if shutil.which("cmake") is None:
        os.environ["PATH"] = str(Path(sys.executable).parent) + os.pathsep + old_path
    try:
        if shutil.which("cmake") is None:
            raise BuildError("cmake not found: install it (pip install cmake)")
        yield
    finally:
        os.environ["PATH"] = old_path


@contextlib.contextmanager
def _output_to(log_path: Path) -> Iterator[None]:
    """Send the compiler output (file descriptors 1 and 2) to ``log_path``."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    with open(log_path, "wb") as log:
        os.dup2(log.fileno(), 1)
        os.dup2(log.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])


def _zip_dir(unzip_dir: Path, fmu_path: Path) -> None:
    with zipfile.ZipFile(fmu_path, "w", zipfile.ZIP_DEFLATED) as archive:
        for path in sorted(p for p in unzip_dir.rglob("*") if p.is_file()):
            info = zipfile.ZipInfo(path.relative_to(unzip_dir).as_posix(), _ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            archive.writestr(info, path.read_bytes())


def build_fmu(fmi_version: int, out_dir: Path) -> Path:
    """Compile the FMU for ``fmi_version`` (2 or 3) into ``out_dir``; return its path."""
    _check_version(fmi_version)
    out_dir = Path(out_dir).resolve()
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="canloop-fmu-") as tmp:
        unzip_dir = Path(tmp, "fmu").resolve()  # fmpy needs an absolute unzip dir
        build_dir = Path(tmp, "build")
        build_dir.mkdir()
        stage_fmu(fmi_version, unzip_dir)
        log_path = Path(tmp, "build.log")
        try:
            with _cmake_on_path(), _output_to(log_path):
                build_platform_binary(unzip_dir, build_dir, cmake_options=dict(CMAKE_OPTIONS))
        except BuildError:
            raise
        except Exception as error:
            kept_log = out_dir / f"build-fmi{fmi_version}.log"  # outlives the temp dir
            if log_path.exists():
                shutil.copyfile(log_path, kept_log)
            raise BuildError(
                f"building the FMI {fmi_version}.0 FMU failed ({error}); compiler output in "
                f"{kept_log}"
            ) from error
        partial = out_dir / (FMU_NAMES[fmi_version] + ".partial")
        _zip_dir(unzip_dir, partial)
        fmu_path = out_dir / FMU_NAMES[fmi_version]
        os.replace(partial, fmu_path)  # atomic: concurrent builders never see half a zip
    return fmu_path


def cache_dir() -> Path:
    """Where built FMUs are cached: ``$CANLOOP_CACHE_DIR`` or ``~/.cache/canloop``."""
    root = os.environ.get("CANLOOP_CACHE_DIR")
    return Path(root) if root else Path.home() / ".cache" / "canloop"


def cached_fmu_path(fmi_version: int) -> Path:
    """The path ``ensure_fmu`` returns (whether or not it exists yet)."""
    return cache_dir() / "fmu" / source_hash(fmi_version)[:20] / FMU_NAMES[fmi_version]


def ensure_fmu(fmi_version: int = 2) -> Path:
    """A built FMU for ``fmi_version``, compiled on first use and cached by source hash."""
    path = cached_fmu_path(fmi_version)
    if path.is_file():
        return path
    return build_fmu(fmi_version, path.parent)
