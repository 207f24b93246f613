"""Opening python-can buses from CLI options and python-can's own configuration.

``interface``/``channel``/``bitrate``/``fd`` given on the command line win; anything left as
None is resolved by python-can itself (``can.util.load_config``: the ``CAN_INTERFACE``,
``CAN_CHANNEL``, ``CAN_BITRATE`` and ``CAN_CONFIG`` environment variables, then the config
files ``~/can.conf``, ``/etc/can.conf``, ``~/.can``, ``~/.canrc``; any further key there, e.g.
``app_name`` for Vector or ``data_bitrate``, reaches the interface as python-can passes it).
Without any configuration the bench uses the in-process ``virtual`` interface. Every failure
becomes one CanloopError line.
"""

from __future__ import annotations

import itertools
import queue
import time
from typing import Any

import can
from can.interfaces.virtual import VirtualBus, channels_lock

from can_bridge.codec.frame import copy_frame
from core.errors import CanloopError

#: Interfaces the bench refuses: udp_multicast would put bench traffic on the network.
FORBIDDEN_INTERFACES = frozenset({"udp_multicast"})
DEFAULT_BITRATE = 500_000

_virtual_ids = itertools.count()


def private_virtual_channel(prefix: str = "canloop") -> str:
    """A virtual channel name no other run in this process shares.

    ``virtual`` channels are per process, so a counter suffices; no PID, so the channel column
    of a lockstep bus log is the same on every invocation (``canloop-0`` for a CLI run).
    """
    return f"{prefix}-{next(_virtual_ids)}"


class FrameQueue(queue.SimpleQueue):  # type: ignore[type-arg]
    """A receive queue: CPython's C-implemented ``SimpleQueue`` (no Python-level lock or
    condition per put/get, unlike ``queue.Queue``) with ``queue.Queue``'s bound: when
    ``maxsize`` frames wait, ``put_nowait`` raises ``queue.Full`` (the sender counts a drop).
    ``accepts``: the bus's receive filter, applied on delivery; ``dropped``: frames lost."""

    def __init__(self, maxsize: int = 0) -> None:
        super().__init__()
        self.maxsize = maxsize
        self.dropped = 0
        self.accepts: Any = None

    def put_nowait(self, item: can.Message) -> None:  # type: ignore[override]
        if 0 < self.maxsize <= self.qsize():
            raise queue.Full
        self.put(item)


class SharedFrameVirtualBus(VirtualBus):
    """python-can's ``virtual`` bus, delivering shallow copies of each frame.

    ``VirtualBus.send`` deep-copies every frame once per receiver (5 us each, the largest
    single cost of an in-process lockstep step). The bench never mutates a frame's data after
    sending it, so receivers may share the payload; timestamp, channel and is_rx stay per
    receiver, exactly as in ``VirtualBus``. Its receive queue is a ``FrameQueue``.
    Interoperates with plain virtual buses on the same channel.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        plain = self.queue
        fast = FrameQueue(plain.maxsize)
        with channels_lock:  # swap python-can's queue.Queue for ours, in place
            self.channel[self.channel.index(plain)] = fast
        self.queue = fast  # type: ignore[assignment]
        # receive filters act on delivery, as SocketCAN's do in the kernel: a frame this bus
        # does not accept never takes a place in its (bounded) queue
        fast.accepts = self._accepts

    def _apply_filters(self, filters: Any) -> None:
        """Also keep exact-id filters (standard ids, full mask: the bench's) as a set, so the
        check per delivered frame is one set look-up instead of python-can's filter loop."""
        exact = filters and all(f.get("can_mask") == 0x7FF and f.get("extended") is False
                                for f in filters)  # fmt: skip
        self._exact_ids = frozenset(f["can_id"] for f in filters) if exact else None

    def _accepts(self, msg: can.Message) -> bool:
        if self._filters is None:
            return True
        ids = getattr(self, "_exact_ids", None)
        if ids is not None:
            return not msg.is_extended_id and msg.arbitration_id in ids
        return self._matches_filters(msg)

    def recv(self, timeout: float | None = None) -> can.Message | None:
        """``BusABC.recv``, with a direct path for the lockstep drains' non-blocking polls
        (which, unlike ``BusABC.recv(0)``, does not give up at the first filtered frame)."""
        if timeout == 0.0:  # nothing to wait for
            self._check_if_open()
            while True:
                try:
                    msg = self.queue.get_nowait()
                except queue.Empty:
                    return None
                if self._accepts(msg):
                    return msg
        return super().recv(timeout)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self._check_if_open()
        timestamp = msg.timestamp if self.preserve_timestamps else time.time()
        all_sent = True
        own = self.queue
        for bus_queue in self.channel:
            if bus_queue is own and not self.receive_own_messages:
                continue
            accepts = getattr(bus_queue, "accepts", None)
            if accepts is not None and not accepts(msg):
                continue
            msg_copy = copy_frame(msg)
            msg_copy.timestamp = timestamp
            msg_copy.channel = self.channel_id
            msg_copy.is_rx = bus_queue is not own
            if bus_queue.maxsize > 0:  # bounded (the bench's buses): a full receiver drops
                try:
                    bus_queue.put_nowait(msg_copy)
                except queue.Full:  # like a CAN controller's overrun: counted, sender unaware
                    bus_queue.dropped = getattr(bus_queue, "dropped", 0) + 1  # type: ignore[attr-defined]
                continue
            try:
                bus_queue.put(msg_copy, block=True, timeout=timeout)
            except queue.Full:
                all_sent = False
        if not all_sent:
            raise can.CanOperationError("Could not send message to one or more recipients")


def resolve_bus_config(
    interface: str | None = None, channel: str | None = None
) -> tuple[str, str]:
    """(interface, channel) from the arguments, else python-can's config, else a private
    ``virtual`` channel; every bus of one run is opened with the result."""
    if interface in FORBIDDEN_INTERFACES:
        raise CanloopError(f"interface {interface!r} is not allowed on this bench")
    try:
        given = {k: v for k, v in (("interface", interface), ("channel", channel)) if v}
        config = can.util.load_config(config=given)
    except can.CanInterfaceNotImplementedError as error:
        if interface is not None:
            raise CanloopError(f"unknown CAN interface {interface!r}: {error}") from None
        config = {}  # nothing configured anywhere: the embedded default below
    resolved_interface = interface or config.get("interface") or "virtual"
    resolved_channel = channel or config.get("channel")
    if resolved_interface in FORBIDDEN_INTERFACES:
        raise CanloopError(f"interface {resolved_interface!r} is not allowed on this bench")
    if resolved_channel is None:
        if resolved_interface != "virtual":
            raise CanloopError(f"interface {resolved_interface!r} needs --channel")
        resolved_channel = private_virtual_channel()
    return resolved_interface, str(resolved_channel)


def bus_options(
    interface: str, bitrate: int | None = None, fd: bool | None = None
) -> dict[str, Any]:
    """The keyword arguments the bench opens ``interface`` with: the bit rate (argument, else
    python-can's config, else 500 kbit/s) for adapters that set it, ``fd`` when asked for.
    SocketCAN's bit rate belongs to the link (``ip link``) and the virtual bus has none, so an
    explicit ``bitrate`` for them is an error, not silently dropped."""
    options: dict[str, Any] = {}
    if interface in ("virtual", "socketcan"):
        if bitrate is not None:
            where = ("set it on the link: ip link set can0 type can bitrate N"
                     if interface == "socketcan" else "the virtual bus has no bit rate")
            raise CanloopError(f"--bitrate with {interface}: {where}")
    else:
        try:
            configured = can.util.load_config(config={"interface": interface}).get("bitrate")
        except can.CanInterfaceNotImplementedError:
            configured = None
        options["bitrate"] = int(bitrate or configured or DEFAULT_BITRATE)
    if fd:
        options["fd"] = True
    return options


def open_bus(
    interface: str | None = None,
    channel: str | None = None,
    bitrate: int | None = None,
    fd: bool | None = None,
    **kwargs: Any,
) -> can.BusABC:
    """Open a bus; defaults to ``virtual`` when neither options nor python-can config say."""
    resolved_interface, resolved_channel = resolve_bus_config(interface, channel)
    options: dict[str, Any] = dict(kwargs)
    options.update(bus_options(resolved_interface, bitrate, fd))
    if resolved_interface == "virtual":
        options.setdefault("preserve_timestamps", True)
        options.pop("fd", None)  # the virtual bus carries FD frames either way
    try:
        if resolved_interface == "virtual":
            return SharedFrameVirtualBus(channel=resolved_channel, **options)
        return can.Bus(interface=resolved_interface, channel=resolved_channel, **options)
    except can.CanInterfaceNotImplementedError as error:
        raise CanloopError(f"unknown CAN interface {resolved_interface!r}: {error}") from None
    except (can.CanError, OSError, ValueError, TypeError) as error:
        raise CanloopError(
            f"cannot open {resolved_interface} channel {resolved_channel!r}: {error}"
        ) from None


# --- flood protection: receive filters, bounded queues, dropped-frame counts ----------------

#: Receive-queue bound of the bench's virtual buses (frames); a SocketCAN socket's default
#: receive buffer (~200 kB) holds a few hundred frames, so the two behave alike under a flood.
VIRTUAL_RX_QUEUE = 1024
#: SOL_SOCKET option that attaches the socket's cumulative drop count to every received frame.
SO_RXQ_OVFL = 40


def receive_filters(node: str, db: Any = None) -> list[dict[str, Any]]:
    """python-can ``can_filters`` passing exactly the frames the DBC lists ``node`` as a
    receiver of (every other id is dropped by the kernel on SocketCAN, in software on the
    virtual bus, before any Python code sees it); ``node="*"``: every DBC message."""
    from dbc import load_database

    database = db if db is not None else load_database()
    ids = sorted(m.frame_id for m in database.messages
                 if node == "*" or any(node in s.receivers for s in m.signals))  # fmt: skip
    if not ids:
        raise ValueError(f"the DBC lists no message received by node {node!r}")
    return [{"can_id": frame_id, "can_mask": 0x7FF, "extended": False} for frame_id in ids]


class _OverflowSocket:
    """Wraps a CAN_RAW socket for python-can's ``capture_message``: asks the kernel for the
    SO_RXQ_OVFL ancillary field as well and keeps its drop count, handing python-can only the
    timestamp field it expects."""

    def __init__(self, sock: Any) -> None:
        self.sock = sock
        self.dropped = 0

    def recvmsg(self, bufsize: int, ancbufsize: int = 0) -> tuple[bytes, list, int, Any]:
        import socket
        import struct

        data, ancillary, flags, address = self.sock.recvmsg(bufsize,
                                                            ancbufsize + socket.CMSG_SPACE(4))
        kept = []
        for level, kind, payload in ancillary:
            if level == socket.SOL_SOCKET and kind == SO_RXQ_OVFL and len(payload) >= 4:
                self.dropped = struct.unpack_from("=I", payload)[0]
            else:
                kept.append((level, kind, payload))
        return data, kept, flags, address


def _counting_socketcan_class() -> type[can.BusABC]:
    """python-can's SocketcanBus with the kernel's receive-queue drop count (SO_RXQ_OVFL)."""
    from can.interfaces.socketcan import socketcan as sc

    class CountingSocketcanBus(sc.SocketcanBus):
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            import socket

            self._overflow = _OverflowSocket(self.socket)
            self.socket.setsockopt(socket.SOL_SOCKET, SO_RXQ_OVFL, 1)

        @property
        def dropped_frames(self) -> int:
            return self._overflow.dropped

        def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
            import select

            try:
                ready, _, _ = select.select([self.socket], [], [], timeout)
            except OSError as error:
                raise can.CanOperationError(f"Failed to receive: {error.strerror}",
                                            error.errno) from error  # fmt: skip
            if not ready:
                return None, self._is_filtered
            msg = sc.capture_message(self._overflow, self.channel == "")  # type: ignore[arg-type]
            if msg is not None and not msg.channel and self.channel:
                msg.channel = self.channel
            return msg, self._is_filtered

    return CountingSocketcanBus


def dropped_frames(bus: can.BusABC) -> int | None:
    """Frames the receive side of ``bus`` lost (queue or socket buffer full); None when the
    interface cannot tell."""
    if isinstance(bus, SharedFrameVirtualBus):
        return int(getattr(bus.queue, "dropped", 0))
    count = getattr(bus, "dropped_frames", None)
    return None if count is None else int(count)


def open_node_bus(
    interface: str | None = None,
    channel: str | None = None,
    *,
    receives: str | None = None,
    bitrate: int | None = None,
    fd: bool | None = None,
) -> can.BusABC:
    """A bench bus: filtered to the DBC node ``receives`` (None: every frame, the recorder),
    bounded receive queue on ``virtual``, dropped frames counted on ``socketcan``; ``bitrate``
    and ``fd`` as :func:`open_bus` takes them (other adapters)."""
    resolved_interface, resolved_channel = resolve_bus_config(interface, channel)
    filters = receive_filters(receives) if receives is not None else None
    if resolved_interface == "socketcan":
        try:
            return _counting_socketcan_class()(channel=resolved_channel, can_filters=filters)
        except (can.CanError, OSError, ValueError) as error:
            raise CanloopError(
                f"cannot open socketcan channel {resolved_channel!r}: {error}"
            ) from None
    extra: dict[str, Any] = {"can_filters": filters}
    if resolved_interface == "virtual":
        extra["rx_queue_size"] = VIRTUAL_RX_QUEUE
    return open_bus(resolved_interface, resolved_channel, bitrate, fd, **extra)


#: linux/can.h and linux/can/raw.h: inverted filter flag, SOL_CAN_RAW, CAN_RAW_JOIN_FILTERS.
CAN_INV_FILTER = 0x20000000
SOL_CAN_RAW = 101
CAN_RAW_JOIN_FILTERS = 6


def open_foreign_bus(
    interface: str | None = None,
    channel: str | None = None,
    bitrate: int | None = None,
    fd: bool | None = None,
) -> can.BusABC:
    """A bus receiving every frame that is *not* a DBC message (standard id of the DBC): the
    recorder's second socket. SocketCAN: one inverted filter per DBC id, joined (AND); the
    virtual bus: the same rule on delivery."""
    from dbc import load_database

    ids = frozenset(m.frame_id for m in load_database().messages)
    resolved_interface, resolved_channel = resolve_bus_config(interface, channel)
    if resolved_interface == "socketcan":
        import can.interfaces.socketcan.constants as constants

        filters = [{"can_id": i | CAN_INV_FILTER, "can_mask": 0x7FF | constants.CAN_EFF_FLAG}
                   for i in sorted(ids)]  # fmt: skip
        try:
            bus = _counting_socketcan_class()(channel=resolved_channel, can_filters=filters)
            bus.socket.setsockopt(SOL_CAN_RAW, CAN_RAW_JOIN_FILTERS, 1)  # type: ignore[attr-defined]
        except (can.CanError, OSError, ValueError) as error:
            raise CanloopError(
                f"cannot open socketcan channel {resolved_channel!r}: {error}"
            ) from None
        return bus
    extra: dict[str, Any] = {"rx_queue_size": VIRTUAL_RX_QUEUE} if (
        resolved_interface == "virtual") else {}  # fmt: skip
    bus = open_bus(resolved_interface, resolved_channel, bitrate, fd, **extra)
    if isinstance(bus, SharedFrameVirtualBus):
        bus.queue.accepts = lambda m: m.is_extended_id or m.arbitration_id not in ids  # type: ignore[attr-defined]
    return bus
