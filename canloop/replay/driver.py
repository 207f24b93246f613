"""CAN log replay: the recorded inputs of a bus log into a fresh controller, its answers out.

    read_log(path)                 python-can reader by suffix -> frames + read defects
                                   (can_bridge.logs)
    replay_offline(frames, ...)    a fresh ControllerNode answers each input sample, in log
                                   order, as fast as possible (deterministic)
    replay_onto(frames, bus, ...)  the plant side played onto a live bus with the recorded
                                   timing (can.MessageSync); a running controller answers
    sample_table(frames)           E2E checks and grouping by sample k, for the recorded log
                                   and the replayed one alike (can_bridge.sample_table)

``canloop.replay.compare`` then compares the two tables sample by sample.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass

import can

from can_bridge.codec import Authenticator, Codec
from can_bridge.controller_node import ControllerNode
from can_bridge.sample_table import plant_side
from core.controller import Controller

CAPTURE_POLL = 0.02  # s: receive timeout of the capture thread
SETTLE_QUIET = 0.5  # s without a frame after the last input: the controller has answered
SETTLE_LIMIT = 10.0  # s: longest wait for the last answers




@dataclass
class OfflineReplay:
    """The replayed log (the plant side with the fresh controller's answers interleaved)."""

    frames: list[can.Message]
    controller_samples: int
    controller_errors: list[str]


def replay_offline(
    frames: Sequence[can.Message], controller: Controller, ts: float,
    authenticator: Authenticator | None = None,
) -> OfflineReplay:  # fmt: skip
    """Feed the plant side of ``frames`` into a fresh ControllerNode, in recorded order.

    Each answer is inserted right after the input frame that completed its sample, as on a
    live bus; deterministic and as fast as the law runs (no clock, hence no watchdog).
    ``authenticator``: the node verifies BenchControl and signs its commands (SecOC).
    """
    if not ts > 0.0:
        raise ValueError(f"sample period must be positive, got {ts!r}")
    replayed: list[can.Message] = []
    node = ControllerNode(controller, replayed.append, ts,
                          codec=Codec(authenticator=authenticator))  # fmt: skip
    for msg in plant_side(frames, node.codec):
        replayed.append(msg)
        try:
            node.on_message_received(msg)
        except Exception as error:  # a raising law must not end the replay silently
            node.on_error(error)
    return OfflineReplay(replayed, node.stats.samples, node.stats.listener_errors)


def _outgoing(msg: can.Message, timestamp: float) -> can.Message:
    """A copy to send: the recorded channel name is the recording bus's, not ours."""
    return can.Message(
        timestamp=timestamp, arbitration_id=msg.arbitration_id, is_extended_id=msg.is_extended_id,
        is_remote_frame=msg.is_remote_frame, is_error_frame=msg.is_error_frame, is_fd=msg.is_fd,
        dlc=msg.dlc, data=msg.data, is_rx=False,
    )  # fmt: skip


def replay_onto(
    frames: Sequence[can.Message],
    player: can.BusABC,
    capture: can.BusABC,
    *,
    speed: float = 1.0,
    settle_quiet: float = SETTLE_QUIET,
    settle_limit: float = SETTLE_LIMIT,
) -> list[can.Message]:
    """Play the plant side of ``frames`` onto ``player`` with the recorded timing; return
    everything ``capture`` (a second bus on the same channel) saw, in bus order.

    Timing: can.MessageSync on the recorded timestamps divided by ``speed`` (gap-based, so
    sim-time logs starting at 0 play as well). After the last frame, capture continues until
    the bus is quiet for ``settle_quiet`` s (at most ``settle_limit`` s).
    """
    if not speed > 0.0:
        raise ValueError(f"speed must be positive, got {speed!r}")
    inputs = [_outgoing(msg, msg.timestamp / speed) for msg in plant_side(frames)]
    captured: list[can.Message] = []
    stop = threading.Event()
    last_arrival = [time.monotonic()]

    def receive() -> None:
        while not stop.is_set():
            msg = capture.recv(CAPTURE_POLL)
            if msg is not None:
                captured.append(msg)
                last_arrival[0] = time.monotonic()

    worker = threading.Thread(target=receive, name="replay-capture", daemon=True)
    worker.start()
    try:
        for msg in can.MessageSync(inputs, timestamps=True):
            player.send(msg)
        deadline = time.monotonic() + settle_limit
        while time.monotonic() < deadline:
            if time.monotonic() - last_arrival[0] >= settle_quiet:
                break
            time.sleep(CAPTURE_POLL)
    finally:
        stop.set()
        worker.join(5.0)
    return captured
