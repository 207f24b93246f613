"""Checks run INSIDE the UML guest by tests/test_uml_vcan.py; writes one JSON result file.

Usage (in the guest):  python tests/uml_guest_checks.py RESULT.json WORK_DIR
Each check records what it saw; the host-side tests assert on it.
"""

from __future__ import annotations

import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import can
from uml_guest_support import run_checks

CHANNEL = "vcan0"
#: candump's socket receive buffer [bytes] (-r, as root past rmem_max): a loaded guest that
#: schedules candump late must not drop frames of the run it captures.
CANDUMP_BUFFER = 16 * 1024 * 1024
RECV_TIMEOUT = 5.0  # s per frame; generous for a loaded host, never hit on success
READY_TIMEOUT = 10.0  # s for candump to bind its socket
LATENCY_FRAMES = 1000
PING_ID, PONG_ID = 0x101, 0x102
ARPHRD_CAN = 280
IFF_UP = 0x1


def frames() -> list[can.Message]:
    """Standard 11-bit frames covering every DLC 0..8 and the id range ends."""
    ids = [0x000, 0x123, 0x7FF, 0x5A5, 0x001, 0x400, 0x0F0, 0x7FE, 0x3C3]
    return [
        can.Message(
            arbitration_id=can_id,
            is_extended_id=False,
            data=bytes((dlc * 17 + k) & 0xFF for k in range(dlc)),
        )
        for dlc, can_id in enumerate(ids)
    ]


def as_record(message: can.Message) -> dict[str, object]:
    return {
        "id": message.arbitration_id,
        "extended": message.is_extended_id,
        "dlc": message.dlc,
        "data": bytes(message.data).hex(),
    }


def receive(bus: can.BusABC, count: int) -> list[dict[str, object]]:
    received = []
    for _ in range(count):
        message = bus.recv(timeout=RECV_TIMEOUT)
        if message is None:
            break
        received.append(as_record(message))
    return received


def check_environment() -> dict[str, object]:
    net = Path("/sys/class/net") / CHANNEL
    shm_probe = Path("/dev/shm/canloop-uml-probe")
    shm_probe.write_bytes(b"x")
    shm_probe.unlink()
    return {
        "python": list(sys.version_info[:3]),
        "kernel_release": platform.release(),
        "urandom_bytes": len(os.urandom(32)),
        "dev_shm_writable": True,
        "iface_type": int((net / "type").read_text()),
        "iface_up": bool(int((net / "flags").read_text(), 16) & IFF_UP),
    }


def check_round_trip() -> dict[str, object]:
    sent = frames()
    with (
        can.Bus(interface="socketcan", channel=CHANNEL) as sender,
        can.Bus(interface="socketcan", channel=CHANNEL) as receiver,
    ):
        for message in sent:
            sender.send(message)
        return {"sent": [as_record(m) for m in sent], "received": receive(receiver, len(sent))}


def check_latency() -> dict[str, object]:
    """Ping-pong between two sockets: median round trip over LATENCY_FRAMES frames."""
    round_trips: list[float] = []
    with (
        can.Bus(interface="socketcan", channel=CHANNEL) as pinger,
        can.Bus(interface="socketcan", channel=CHANNEL) as ponger,
    ):
        for k in range(LATENCY_FRAMES):
            payload = k.to_bytes(2, "little")
            start = time.perf_counter()
            pinger.send(can.Message(arbitration_id=PING_ID, is_extended_id=False, data=payload))
            ping = ponger.recv(timeout=RECV_TIMEOUT)
            if ping is None:
                break
            ponger.send(can.Message(arbitration_id=PONG_ID, is_extended_id=False, data=ping.data))
            pong = pinger.recv(timeout=RECV_TIMEOUT)
            if pong is None or bytes(pong.data) != payload:
                break
            round_trips.append(time.perf_counter() - start)
    return {
        "frames": len(round_trips),
        "median_s": statistics.median(round_trips) if round_trips else None,
        "p99_s": sorted(round_trips)[int(0.99 * len(round_trips))] if round_trips else None,
    }


def raw_receivers() -> int:
    """Number of CAN_RAW receivers registered on CHANNEL (/proc/net/can/rcvlist_all)."""
    text = Path("/proc/net/can/rcvlist_all").read_text()
    return sum(1 for line in text.splitlines() if line.strip().startswith(CHANNEL))


def check_candump(work: Path) -> dict[str, object]:
    sent = frames()
    log_path = work / "candump.log"
    with can.Bus(interface="socketcan", channel=CHANNEL) as sender:
        baseline = raw_receivers()
        with log_path.open("w") as log:
            dump = subprocess.Popen(
                ["candump", "-r", str(CANDUMP_BUFFER), "-L", "-n", str(len(sent)), CHANNEL],
                stdout=log, stderr=subprocess.PIPE,
            )
            deadline = time.monotonic() + READY_TIMEOUT
            while raw_receivers() == baseline and time.monotonic() < deadline:
                time.sleep(0.01)
            for message in sent:
                sender.send(message)
            try:
                returncode = dump.wait(timeout=READY_TIMEOUT)
            except subprocess.TimeoutExpired:
                dump.kill()
                returncode = dump.wait()
    parsed = [as_record(m) for m in can.LogReader(log_path)]
    return {
        "returncode": returncode,
        "sent": [as_record(m) for m in sent],
        "parsed": parsed,
        "channels": sorted({line.split()[1] for line in log_path.read_text().splitlines() if line}),
    }


def check_canplayer(work: Path) -> dict[str, object]:
    sent = frames()
    log_path = work / "replay.log"
    with can.Logger(log_path) as writer:  # CanutilsLogWriter, chosen by the .log suffix
        for k, message in enumerate(sent):
            message.timestamp = 1000.0 + 0.001 * k
            message.channel = CHANNEL
            writer(message)
    with can.Bus(interface="socketcan", channel=CHANNEL) as receiver:
        player = subprocess.run(
            ["canplayer", "-I", str(log_path), f"{CHANNEL}={CHANNEL}"],
            capture_output=True,
            text=True,
            timeout=60,
            check=False,
        )
        received = receive(receiver, len(sent))
    return {
        "returncode": player.returncode,
        "stderr": player.stderr,
        "sent": [as_record(m) for m in sent],
        "received": received,
    }


def main() -> int:
    work = Path(sys.argv[2])
    return run_checks({
        "environment": check_environment,
        "round_trip": check_round_trip,
        "latency": check_latency,
        "candump": lambda: check_candump(work),
        "canplayer": lambda: check_canplayer(work),
    })


if __name__ == "__main__":
    sys.exit(main())
