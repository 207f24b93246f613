"""core/lazy_mf4.py: python-can's MF4 module (and asammdf) load on the first .mf4 file, not at
``import can``; MF4 logs still write and read through ``can.Logger``/``can.LogReader``."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import can

from core import lazy_mf4

REPO = Path(__file__).resolve().parents[1]


def run_fresh(code: str) -> str:
    """``code`` in a fresh interpreter (this one has imported ``can`` long ago); its stdout."""
    done = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=REPO,
                          capture_output=True, text=True, timeout=300)  # fmt: skip
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_the_bench_processes_start_without_asammdf(tmp_path: Path) -> None:
    out = run_fresh(f"""
        import sys
        import canloop.commands.controller, canloop.commands.plant, canloop.bench
        import can, cantools
        print("before", "asammdf" in sys.modules, "pandas" in sys.modules)
        with can.Logger({str(tmp_path / "x.mf4")!r}) as log:
            log.on_message_received(can.Message(timestamp=1.5, arbitration_id=0x110,
                                                data=b"\\x01\\x02", is_extended_id=False))
        print("after", "asammdf" in sys.modules)
        (msg,) = list(can.LogReader({str(tmp_path / "x.mf4")!r}))
        print("read", hex(msg.arbitration_id), bytes(msg.data).hex(), msg.timestamp)
    """)
    assert out.split("\n")[:3] == ["before False False", "after True", "read 0x110 0102 1.5"]


def test_the_real_classes_are_built_and_the_stand_ins_fit_python_can_s_dispatch(
    tmp_path: Path,
) -> None:
    out = run_fresh(f"""
        import canloop, can
        from can.io.generic import BinaryIOMessageReader, BinaryIOMessageWriter
        print(issubclass(can.MF4Writer, BinaryIOMessageWriter),
              issubclass(can.MF4Reader, BinaryIOMessageReader))
        writer = can.Logger({str(tmp_path / "y.mf4")!r})
        print(type(writer).__module__, type(writer).__name__, type(writer) is can.MF4Writer)
        writer.stop()
        second = can.MF4Writer({str(tmp_path / "z.mf4")!r})
        print(type(second) is type(writer))  # the real module loads once
        second.stop()
    """)
    assert out.split("\n")[:3] == ["True True", "can.io.mf4 MF4Writer False", "True"]


def test_without_asammdf_python_can_s_own_error_comes_through(tmp_path: Path) -> None:
    out = run_fresh(f"""
        import sys
        sys.modules["asammdf"] = None  # as if it were not installed
        import canloop, can
        try:
            can.Logger({str(tmp_path / "x.mf4")!r})
        except NotImplementedError as error:
            print("refused:", error)
    """)
    assert out.startswith("refused: The asammdf package was not found")


def test_install_after_can_is_imported_changes_nothing() -> None:
    finders = list(sys.meta_path)
    writer_class = can.MF4Writer
    lazy_mf4.install()
    lazy_mf4.install()
    assert sys.meta_path == finders and can.MF4Writer is writer_class
