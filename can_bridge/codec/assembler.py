"""Sample assembly: accepted frames -> complete samples (frames of two counters never mix)."""

from __future__ import annotations

from collections import Counter
from typing import TYPE_CHECKING

from can_bridge.codec.schema import Decoded, Sample, SampleKind

if TYPE_CHECKING:
    from can_bridge.codec.pipeline import Codec


class _Pending:
    """A partial sample: its counter, the signals of the frames so far, their latest time."""

    __slots__ = ("counter", "signals", "timestamp")

    def __init__(self, counter: int, name: str, signals: dict[str, float],
                 timestamp: float) -> None:  # fmt: skip
        self.counter = counter
        self.signals = {name: signals}
        self.timestamp = timestamp


class SampleAssembler:
    """Combine accepted frames into samples; frames with different counters never mix.

    A partial sample is dropped (counted in ``incomplete``) when a frame of the same kind
    arrives with another counter, or when one of its messages arrives twice. A sample's
    timestamp is that of its latest frame.
    """

    def __init__(self, codec: Codec) -> None:
        self._codec = codec
        self._kinds = {name: (kind, len(codec.messages_of(kind))) for kind in SampleKind
                       for name in codec.messages_of(kind)}  # fmt: skip
        self._pending: dict[SampleKind, _Pending] = {}
        self.incomplete: Counter[SampleKind] = Counter()
        self.completed: Counter[SampleKind] = Counter()

    def add(self, decoded: Decoded) -> Sample | None:
        """Feed one accepted frame; return the sample it completes, else None."""
        name = decoded.message_name
        entry = self._kinds.get(name)
        if entry is None:
            raise ValueError(f"message {name} belongs to no sample kind")
        kind, size = entry
        counter, timestamp = decoded.counter, decoded.timestamp
        pending = self._pending.get(kind)
        if pending is not None and (pending.counter != counter or name in pending.signals):
            self.incomplete[kind] += 1
            del self._pending[kind]
            pending = None
        if pending is None:
            if size == 1:  # a one-frame sample: complete at once
                self.completed[kind] += 1
                value = self._codec.sample_value(kind, {name: decoded.signals})
                return Sample(kind, counter, value, timestamp)
            self._pending[kind] = _Pending(counter, name, decoded.signals, timestamp)
            return None
        signals = pending.signals
        signals[name] = decoded.signals
        if timestamp > pending.timestamp:
            pending.timestamp = timestamp
        if len(signals) < size:
            return None
        del self._pending[kind]
        self.completed[kind] += 1
        value = self._codec.sample_value(kind, signals)
        return Sample(kind, counter, value, pending.timestamp)

    def pending_kinds(self) -> tuple[SampleKind, ...]:
        """Kinds with a partial sample waiting for more frames."""
        return tuple(self._pending)

    def reset(self) -> None:
        """Drop every partial sample (each counted as incomplete)."""
        for kind in self._pending:
            self.incomplete[kind] += 1
        self._pending.clear()
