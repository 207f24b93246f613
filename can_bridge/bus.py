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

import copy
import itertools
import queue
import time
from typing import Any

import can
from can.interfaces.virtual import VirtualBus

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


class SharedFrameVirtualBus(VirtualBus):
    """python-can's ``virtual`` bus, delivering shallow copies of each frame.

    ``VirtualBus.send`` deep-copies every frame once per receiver (5 us each, the largest
    single cost of an in-process lockstep step). The bench never mutates a frame's data after
    sending it, so receivers may share the payload; timestamp, channel and is_rx stay per
    receiver, exactly as in ``VirtualBus``. Interoperates with plain virtual buses on the
    same channel.
    """

    def recv(self, timeout: float | None = None) -> can.Message | None:
        """``BusABC.recv``, with a direct path for the lockstep drains' non-blocking polls."""
        if timeout == 0.0 and self._filters is None:  # nothing to filter, nothing to wait for
            self._check_if_open()
            try:
                return self.queue.get_nowait()
            except queue.Empty:
                return None
        return super().recv(timeout)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self._check_if_open()
        timestamp = msg.timestamp if self.preserve_timestamps else time.time()
        all_sent = True
        for bus_queue in self.channel:
            if bus_queue is self.queue and not self.receive_own_messages:
                continue
            msg_copy = copy.copy(msg)
            msg_copy.timestamp = timestamp
            msg_copy.channel = self.channel_id
            msg_copy.is_rx = bus_queue is not self.queue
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
