"""Run a command inside User-Mode Linux (UML) on a real SocketCAN ``vcan`` interface.

The host kernel of a sandbox or CI runner often lacks SocketCAN. Debian's ``user-mode-linux``
package ships a kernel (``linux.uml``) whose modules include ``can``, ``can-raw``, ``can-bcm``,
``can-dev`` and ``vcan``. The guest mounts the host's whole filesystem as its root (hostfs), so
the project's venv runs unchanged inside it. One run:

    host: write init script -> boot linux.uml init=SCRIPT -> wait (timeout kills the group)
    guest: mount proc/sys/shm -> insmod CAN modules -> ip link add vcanN -> cd cwd -> CMD
           -> write exit code, stdout, stderr to the run directory -> sync -> poweroff -f
    host: read exit code and output back

FPU caveat: UML 6.1 saves guest FPU state through a fixed 832-byte XSAVE buffer. On hosts whose
XSAVE area is larger (AVX-512, AMX) the host kernel rejects it (``ptrace set fp regs failed,
errno = 14``, guest init dies at once). Then the kernel is started under a seccomp filter that
makes ``PTRACE_{GET,SET}REGSET(NT_X86_XSTATE)`` fail, so UML falls back to FXSAVE (x87/SSE
only); the guest is told not to use AVX (glibc, numpy, OpenBLAS, OpenSSL), whose upper register
halves FXSAVE does not preserve.

Command line:  python -m can_bridge.uml [--timeout S] [--cwd DIR] [--vcan NAME]... -- CMD ...
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import functools
import os
import re
import shlex
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from canloop.errors import CanloopError

UML_KERNEL_NAME = "linux.uml"
UML_MODULES_ROOT = Path("/usr/lib/uml/modules")
INSTALL_HINT = "apt-get install -y user-mode-linux kmod iproute2 can-utils"
# Kernel modules loaded in the guest (dependencies are resolved from modules.dep).
CAN_MODULES = ("can-raw", "can-bcm", "vcan")
GUEST_TOOLS = {"insmod": "kmod", "ip": "iproute2", "poweroff": "systemd-sysv/sysvinit"}
CAN_UTILS_TOOLS = ("candump", "canplayer", "cansend")
PROBE_TIMEOUT = 60.0  # s; a boot takes 1-5 s on an idle machine, far more on a loaded one
KILL_GRACE = 10.0  # s to reap the process group after SIGKILL
CONSOLE_TAIL_LINES = 4
CONSOLE_ERROR = re.compile(r"panic|failed|error|segfault", re.IGNORECASE)
FP_REGS_FAILURE = "ptrace set fp regs failed"
FPU_MODE_ENV = "CANLOOP_UML_FPU"  # auto (default) | xstate | fxsave
INTERFACE_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_.-]{0,14}")  # IFNAMSIZ = 16 with the NUL
MEMORY_SIZE = re.compile(r"[1-9][0-9]*[KMG]")
ENV_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
HOST_ONLY_ENV = frozenset({"PWD", "OLDPWD", "SHLVL", "_"})

# Guest environment in FXSAVE mode: keep every library off AVX (its state is not preserved).
NO_AVX_ENV = {
    "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX,-AVX2,-FMA,-FMA4,-AVX512F,-AVX512CD,-AVX512VL,"
    "-AVX512BW,-AVX512DQ,-AVX512ER,-AVX512PF,-AVX_Fast_Unaligned_Load",
    "NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4 AVX512_ICL AVX512_SPR AVX AVX2 FMA3 F16C "
    "AVX512F AVX512CD AVX512_KNL AVX512_KNM AVX512_SKX AVX512_CLX AVX512_CNL",
    "OPENBLAS_CORETYPE": "Nehalem",
    # CPUID.1:ECX.AVX (bit 60 of word 0); CPUID.7:EBX AVX2 and AVX-512 F/DQ/IFMA/CD/BW/VL.
    "OPENSSL_ia32cap": "~0x1000000000000000:~0xD0230020",
}

# seccomp filter: ptrace(PTRACE_GETREGSET | PTRACE_SETREGSET, pid, NT_X86_XSTATE, ...) -> ENODEV.
AUDIT_ARCH_X86_64 = 0xC000003E
SYS_PTRACE_X86_64 = 101
PTRACE_GETREGSET = 0x4204
PTRACE_SETREGSET = 0x4205
NT_X86_XSTATE = 0x202
ENODEV = 19
BPF_LD_W_ABS = 0x20
BPF_JEQ_K = 0x15
BPF_RET_K = 0x06
SECCOMP_RET_ALLOW = 0x7FFF0000
SECCOMP_RET_ERRNO = 0x00050000
PR_SET_SECCOMP = 22
PR_SET_NO_NEW_PRIVS = 38
SECCOMP_MODE_FILTER = 2
# struct seccomp_data offsets: nr 0, arch 4, instruction_pointer 8, args[i] 16 + 8 i (low word).
SECCOMP_DATA_NR, SECCOMP_DATA_ARCH, SECCOMP_DATA_ARG0, SECCOMP_DATA_ARG2 = 0, 4, 16, 32
FXSAVE_LAUNCH_FLAG = "--exec-kernel-fxsave"


class UmlUnavailable(CanloopError):  # noqa: N818 (the name the project's API uses)
    """User-Mode Linux (or a tool the guest needs) is not installed on this host."""


class UmlError(CanloopError):
    """The guest did not boot or did not report the command's exit code."""


class UmlTimeoutError(UmlError):
    """The guest ran past its timeout and was killed."""


@dataclass(frozen=True)
class UmlResult:
    """Outcome of one command run in the guest."""

    returncode: int
    stdout: str
    stderr: str
    console: str  # the guest kernel's console log (boot messages, panics)
    fpu_mode: str  # "xstate" or "fxsave"


def find_kernel() -> Path | None:
    """Path of the UML kernel binary, or None."""
    found = shutil.which(UML_KERNEL_NAME) or shutil.which(
        UML_KERNEL_NAME, path="/usr/bin:/usr/local/bin"
    )
    return Path(found) if found else None


@functools.cache
def kernel_version(kernel: Path) -> str:
    """Release string of the UML kernel (``linux.uml --version``)."""
    out = subprocess.run(
        [str(kernel), "--version"], capture_output=True, text=True, timeout=30, check=False
    )
    version = out.stdout.strip()
    if out.returncode != 0 or not version:
        raise UmlUnavailable(f"{kernel} --version failed (exit {out.returncode})")
    return version


def resolve_modules(module_dir: Path, names: Sequence[str]) -> list[Path]:
    """Module files for `names` plus dependencies, dependencies first (from modules.dep)."""
    dep_file = module_dir / "modules.dep"
    if not dep_file.is_file():
        raise UmlUnavailable(f"no modules.dep in {module_dir}")
    depends: dict[str, list[str]] = {}
    by_name: dict[str, str] = {}
    for line in dep_file.read_text().splitlines():
        if ":" not in line:
            continue
        module, deps = line.split(":", 1)
        depends[module] = deps.split()
        by_name[Path(module).name.removesuffix(".ko").replace("_", "-")] = module
    ordered: list[str] = []

    def visit(module: str, chain: tuple[str, ...]) -> None:
        if module in ordered:
            return
        if module in chain:
            raise UmlUnavailable(f"dependency cycle in modules.dep at {module}")
        for dep in depends.get(module, []):
            visit(dep, (*chain, module))
        ordered.append(module)

    for name in names:
        module = by_name.get(name.replace("_", "-"))
        if module is None:
            raise UmlUnavailable(f"kernel module {name!r} not in {dep_file}")
        visit(module, ())
    return [module_dir / module for module in ordered]


def _module_dir(kernel: Path) -> Path:
    """The installed module tree matching the kernel's release."""
    module_dir = UML_MODULES_ROOT / kernel_version(kernel)
    if not module_dir.is_dir():
        raise UmlUnavailable(f"UML modules for {kernel.name} not found at {module_dir}")
    return module_dir


def uml_available(*, can_utils: bool = False) -> str | None:
    """None if UML with vcan can run here, else the reason (one line) it cannot."""
    kernel = find_kernel()
    if kernel is None:
        return f"User-Mode Linux kernel {UML_KERNEL_NAME!r} not found (install: {INSTALL_HINT})"
    if sys.platform != "linux" or os.uname().machine != "x86_64":
        return f"UML runs on x86_64 Linux hosts only, not {sys.platform}/{os.uname().machine}"
    try:
        for path in resolve_modules(_module_dir(kernel), CAN_MODULES):
            if not path.is_file():
                return f"kernel module file {path} missing"
    except (UmlUnavailable, OSError, subprocess.SubprocessError) as error:
        return str(error)
    tools = {**GUEST_TOOLS, **dict.fromkeys(CAN_UTILS_TOOLS if can_utils else (), "can-utils")}
    for tool, package in tools.items():
        if _which_sbin(tool) is None:
            return f"{tool!r} not found (Debian package {package}; install: {INSTALL_HINT})"
    shm = Path("/dev/shm")
    if not (shm.is_dir() and os.access(shm, os.W_OK)):
        return "/dev/shm is missing or not writable (UML keeps guest memory there)"
    return None


def _which_sbin(tool: str) -> str | None:
    path = os.environ.get("PATH", "") + ":/usr/local/sbin:/usr/sbin:/sbin:/usr/bin:/bin"
    return shutil.which(tool, path=path)


def seccomp_no_xstate_program() -> bytes:
    """Classic BPF: fail ptrace(PTRACE_{GET,SET}REGSET, _, NT_X86_XSTATE) with ENODEV."""

    def stmt(code: int, k: int) -> bytes:
        return struct.pack("HBBI", code, 0, 0, k)

    def jump(k: int, if_true: int, if_false: int) -> bytes:
        return struct.pack("HBBI", BPF_JEQ_K, if_true, if_false, k)

    allow, deny = stmt(BPF_RET_K, SECCOMP_RET_ALLOW), stmt(BPF_RET_K, SECCOMP_RET_ERRNO | ENODEV)
    return b"".join(
        [
            stmt(BPF_LD_W_ABS, SECCOMP_DATA_ARCH),
            jump(AUDIT_ARCH_X86_64, 0, 7),  # -> allow
            stmt(BPF_LD_W_ABS, SECCOMP_DATA_NR),
            jump(SYS_PTRACE_X86_64, 0, 5),  # -> allow
            stmt(BPF_LD_W_ABS, SECCOMP_DATA_ARG0),
            jump(PTRACE_GETREGSET, 1, 0),  # -> load arg2
            jump(PTRACE_SETREGSET, 0, 2),  # -> allow
            stmt(BPF_LD_W_ABS, SECCOMP_DATA_ARG2),
            jump(NT_X86_XSTATE, 1, 0),  # -> deny
            allow,
            deny,
        ]
    )


def install_no_xstate_filter() -> None:
    """Install the seccomp filter on the calling process (inherited across exec and fork)."""

    class SockFprog(ctypes.Structure):
        _fields_ = (("len", ctypes.c_ushort), ("filter", ctypes.c_void_p))

    program = seccomp_no_xstate_program()
    buffer = ctypes.create_string_buffer(program, len(program))
    fprog = SockFprog(len(program) // 8, ctypes.cast(buffer, ctypes.c_void_p))
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0) != 0:
        raise OSError(ctypes.get_errno(), "prctl(PR_SET_NO_NEW_PRIVS) failed")
    if libc.prctl(PR_SET_SECCOMP, SECCOMP_MODE_FILTER, ctypes.byref(fprog), 0, 0) != 0:
        raise OSError(ctypes.get_errno(), "prctl(PR_SET_SECCOMP) failed")


def _kernel_command(kernel: Path, init: Path, mem: str, fpu_mode: str) -> list[str]:
    boot = [
        str(kernel),
        f"mem={mem}",
        "root=/dev/root",
        "rootfstype=hostfs",
        "rw",
        "quiet",
        f"init={init}",
        "con=null",
        "con0=null,fd:1",
    ]
    if fpu_mode == "xstate":
        return boot
    # A fresh interpreter installs the filter and execs the kernel: no preexec_fn after fork.
    return [sys.executable, "-m", "can_bridge.uml", FXSAVE_LAUNCH_FLAG, *boot]


def _launcher_env() -> dict[str, str]:
    """Host environment for the kernel process; makes can_bridge importable for the launcher."""
    env = dict(os.environ)
    project_root = str(Path(__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join(p for p in (project_root, env.get("PYTHONPATH")) if p)
    return env


def _boot(command: list[str], console: Path, timeout: float) -> int:
    """Run the kernel in its own process group; on timeout kill the whole group."""
    with console.open("wb") as log:
        process = subprocess.Popen(
            command,
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            env=_launcher_env(),
        )
        try:
            return process.wait(timeout=timeout)
        finally:
            _kill_group(process)  # also reaps what a panicked kernel leaves behind


def _kill_group(process: subprocess.Popen[bytes]) -> None:
    """SIGKILL every host process of the guest (UML forks one per guest address space)."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(process.pid, signal.SIGKILL)
    process.wait(timeout=KILL_GRACE)


def _console_summary(console: Path) -> str:
    """The console's error lines (panic, failures), else its last lines, as one line."""
    lines = [line.strip() for line in console.read_text(errors="replace").splitlines()]
    errors = [line for line in lines if CONSOLE_ERROR.search(line)]
    return " | ".join((errors or [line for line in lines if line])[-CONSOLE_TAIL_LINES:])


_FPU_MODE_CACHE: dict[Path, str] = {}


def fpu_mode(kernel: Path | None = None) -> str:
    """"xstate" if the kernel runs as is on this host, "fxsave" if it needs the seccomp filter.

    ``CANLOOP_UML_FPU=xstate|fxsave`` forces a mode; otherwise one trivial boot decides
    (cached per process).
    """
    forced = os.environ.get(FPU_MODE_ENV, "auto")
    if forced in ("xstate", "fxsave"):
        return forced
    if forced != "auto":
        raise ValueError(f"{FPU_MODE_ENV} must be auto, xstate or fxsave, not {forced!r}")
    kernel = kernel or find_kernel()
    if kernel is None:
        raise UmlUnavailable(uml_available() or "UML kernel not found")
    if kernel not in _FPU_MODE_CACHE:
        with tempfile.TemporaryDirectory(prefix="canloop-uml-probe-") as tmp:
            init = Path(tmp) / "init"
            init.write_text("#!/bin/sh\necho probe-ok\npoweroff -f\n")
            init.chmod(0o755)
            console = Path(tmp) / "console.log"
            try:
                _boot(_kernel_command(kernel, init, "64M", "xstate"), console, PROBE_TIMEOUT)
            except subprocess.TimeoutExpired as error:
                raise UmlError(f"UML probe boot timed out after {PROBE_TIMEOUT:g} s") from error
            text = console.read_text(errors="replace")
        if FP_REGS_FAILURE in text:
            _FPU_MODE_CACHE[kernel] = "fxsave"
        elif "probe-ok" in text:
            _FPU_MODE_CACHE[kernel] = "xstate"
        else:
            raise UmlError(f"UML probe boot failed: {text.strip().splitlines()[-1:]}")
    return _FPU_MODE_CACHE[kernel]


def guest_environment(env: Mapping[str, str] | None, mode: str) -> dict[str, str]:
    """Host environment + venv on PATH + `env`; in fxsave mode AVX off unless `env` says else."""
    guest = {
        name: value
        for name, value in os.environ.items()
        if ENV_NAME.fullmatch(name) and name not in HOST_ONLY_ENV
    }
    venv_bin = str(Path(sys.executable).parent)
    path = guest.get("PATH", "/usr/local/bin:/usr/bin:/bin")
    guest["PATH"] = os.pathsep.join([venv_bin, path, "/usr/local/sbin:/usr/sbin:/sbin"])
    guest.setdefault("HOME", "/root")
    guest.setdefault("LANG", "C.UTF-8")
    if mode == "fxsave":
        guest.update(NO_AVX_ENV)
    for name, value in (env or {}).items():
        if not ENV_NAME.fullmatch(name):
            raise ValueError(f"invalid environment variable name {name!r}")
        guest[name] = value
    return guest


def init_script(
    argv: Sequence[str],
    *,
    cwd: Path,
    env: Mapping[str, str],
    modules: Sequence[Path],
    vcan: Sequence[str],
    run_dir: Path,
) -> str:
    """The guest's /sbin/init: set up SocketCAN, run `argv`, report, power off."""
    q = shlex.quote
    lines = [
        "#!/bin/sh",
        "# generated by can_bridge.uml: guest init for one command",
        *(f"export {name}={q(value)}" for name, value in sorted(env.items())),
        f"RUN={q(str(run_dir))}",
        'fail() { echo "$1" > "$RUN/setup_error"; sync; poweroff -f; halt -f; }',
        "mount -t proc proc /proc || fail 'mount /proc failed'",
        "mount -t sysfs sysfs /sys || fail 'mount /sys failed'",
        "[ -c /dev/urandom ] || mount -t devtmpfs devtmpfs /dev || fail 'mount /dev failed'",
        "mkdir -p /dev/shm /dev/pts",
        "mount -t tmpfs -o mode=1777 tmpfs /dev/shm || fail 'mount /dev/shm failed'",
        "mount -t devpts devpts /dev/pts 2>/dev/null",
        "ip link set up dev lo",
    ]
    lines += [f"insmod {q(str(m))} || fail {q(f'insmod {m.name} failed')}" for m in modules]
    for name in vcan:
        lines.append(
            f"ip link add dev {name} type vcan && ip link set up dev {name}"
            f" || fail {q(f'creating {name} failed')}"
        )
    lines += [
        f"cd {q(str(cwd))} || fail {q(f'cd {cwd} failed')}",
        " ".join(q(arg) for arg in argv)
        + ' </dev/null >"$RUN/stdout" 2>"$RUN/stderr"',
        'echo $? > "$RUN/returncode"',
        "sync",
        "poweroff -f",
        "echo o > /proc/sysrq-trigger",
        "halt -f",
        "",
    ]
    return "\n".join(lines)


def _validate(
    argv: Sequence[str], cwd: Path, timeout: float, mem: str, vcan: Sequence[str]
) -> None:
    if isinstance(argv, str) or not argv or not all(isinstance(a, str) and a for a in argv):
        raise ValueError("argv must be a non-empty sequence of non-empty strings")
    if not cwd.is_absolute() or not cwd.is_dir():
        raise ValueError(f"cwd must be an existing absolute directory, got {str(cwd)!r}")
    if not timeout > 0:  # also rejects NaN
        raise ValueError(f"timeout must be > 0 s, got {timeout}")
    if not MEMORY_SIZE.fullmatch(mem):
        raise ValueError(f"mem must look like 512M or 1G, got {mem!r}")
    if isinstance(vcan, str) or len(set(vcan)) != len(vcan):
        raise ValueError(f"vcan must be a sequence of distinct interface names, got {vcan!r}")
    for name in vcan:
        if not INTERFACE_NAME.fullmatch(name) or name == "lo":
            raise ValueError(f"invalid interface name {name!r} (1-15 chars, letter first)")


def run_in_uml(
    argv: Sequence[str],
    *,
    cwd: str | os.PathLike[str],
    env: Mapping[str, str] | None = None,
    timeout: float,
    mem: str = "1G",
    vcan: Sequence[str] = ("vcan0",),
) -> UmlResult:
    """Boot UML, create and up the `vcan` interfaces, run `argv` in `cwd`, return its result.

    `timeout` (s) covers boot, command and power-off; past it the guest is killed and
    UmlTimeoutError raised. Raises UmlUnavailable if UML is not installed, UmlError if the guest
    fails before reporting an exit code, ValueError on bad arguments.
    """
    cwd_path = Path(cwd)
    _validate(argv, cwd_path, timeout, mem, vcan)
    reason = uml_available()
    if reason is not None:
        raise UmlUnavailable(reason)
    kernel = find_kernel()
    assert kernel is not None  # uml_available checked it
    mode = fpu_mode(kernel)
    modules = resolve_modules(_module_dir(kernel), CAN_MODULES)
    with tempfile.TemporaryDirectory(prefix="canloop-uml-") as tmp:
        run_dir = Path(tmp)
        init = run_dir / "init"
        init.write_text(
            init_script(
                argv,
                cwd=cwd_path.resolve(),
                env=guest_environment(env, mode),
                modules=modules,
                vcan=vcan,
                run_dir=run_dir,
            )
        )
        init.chmod(0o755)
        console = run_dir / "console.log"
        try:
            _boot(_kernel_command(kernel, init, mem, mode), console, timeout)
        except subprocess.TimeoutExpired as error:
            raise UmlTimeoutError(f"UML guest killed after the {timeout:g} s timeout") from error
        setup_error = run_dir / "setup_error"
        if setup_error.is_file():
            raise UmlError(f"guest setup failed: {setup_error.read_text().strip()}")
        returncode_file = run_dir / "returncode"
        if not returncode_file.is_file():
            raise UmlError(f"guest reported no exit code; console: {_console_summary(console)}")
        return UmlResult(
            returncode=int(returncode_file.read_text().strip()),
            stdout=(run_dir / "stdout").read_text(errors="replace"),
            stderr=(run_dir / "stderr").read_text(errors="replace"),
            console=console.read_text(errors="replace"),
            fpu_mode=mode,
        )


def _exec_kernel_fxsave(boot: Sequence[str]) -> None:
    """Launcher mode: install the no-XSTATE seccomp filter, then exec the kernel."""
    install_no_xstate_filter()
    os.execv(boot[0], list(boot))


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m can_bridge.uml [options] -- CMD ...``: exit with CMD's exit code."""
    args_list = list(sys.argv[1:] if argv is None else argv)
    if args_list[:1] == [FXSAVE_LAUNCH_FLAG]:
        _exec_kernel_fxsave(args_list[1:])
    parser = argparse.ArgumentParser(
        prog="uml-vcan", description="Run a command in User-Mode Linux with SocketCAN vcan."
    )
    parser.add_argument("--timeout", type=float, default=600.0, help="seconds (default 600)")
    parser.add_argument("--cwd", default=os.getcwd(), help="guest working directory")
    parser.add_argument("--mem", default="1G", help="guest memory (default 1G)")
    parser.add_argument(
        "--vcan", action="append", help="vcan interface to create (repeatable; default vcan0)"
    )
    parser.add_argument("--env", action="append", default=[], metavar="NAME=VALUE")
    parser.add_argument("--check", action="store_true", help="only report whether UML works")
    parser.add_argument("command", nargs=argparse.REMAINDER, help="-- CMD [ARG ...]")
    args = parser.parse_args(args_list)
    command = args.command[1:] if args.command[:1] == ["--"] else args.command
    try:
        if args.check:
            reason = uml_available(can_utils=True)
            if reason is not None:
                raise UmlUnavailable(reason)
            print(f"UML ok, FPU mode {fpu_mode()}")
            return 0
        if not command:
            raise ValueError("no command given (usage: uml-vcan [options] -- CMD ...)")
        env = {}
        for item in args.env:
            name, sep, value = item.partition("=")
            if not sep:
                raise ValueError(f"--env expects NAME=VALUE, got {item!r}")
            env[name] = value
        result = run_in_uml(
            command,
            cwd=os.path.abspath(args.cwd),
            env=env,
            timeout=args.timeout,
            mem=args.mem,
            vcan=tuple(args.vcan or ("vcan0",)),
        )
    except (CanloopError, ValueError) as error:
        print(f"uml-vcan: error: {error}", file=sys.stderr)
        return 2
    sys.stdout.write(result.stdout)
    sys.stderr.write(result.stderr)
    return result.returncode


if __name__ == "__main__":
    sys.exit(main())
