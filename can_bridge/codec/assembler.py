"""Sample assembly: accepted frames -> complete samples (frames of two counters never mix)."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from can_bridge.codec.schema import Decoded, Sample, SampleKind

if TYPE_CHECKING:
    from can_bridge.codec.pipeline import Codec


@dataclass(slots=True)
class _Pending:
    counter: int
    frames: dict[str, Decoded] = field(default_factory=dict)


class SampleAssembler:
    """Combine accepted frames into samples; frames with different counters never mix.

    A partial sample is dropped (counted in ``incomplete``) when a frame of the same kind
    arrives with another counter, or when one of its messages arrives twice.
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
        pending = self._pending.get(kind)
        if pending is not None and (pending.counter != decoded.counter or name in pending.frames):
            self.incomplete[kind] += 1
            pending = None
        if pending is None:
            if size == 1:  # a one-frame sample: complete at once
                self.completed[kind] += 1
                value = self._codec.sample_value(kind, {name: decoded.signals})
                return Sample(kind, decoded.counter, value, decoded.timestamp)
            pending = self._pending[kind] = _Pending(decoded.counter)
        pending.frames[name] = decoded
        if len(pending.frames) < size:
            return None
        del self._pending[kind]
        self.completed[kind] += 1
        signals = {name: frame.signals for name, frame in pending.frames.items()}
        timestamp = max(frame.timestamp for frame in pending.frames.values())
        return Sample(kind, pending.counter, self._codec.sample_value(kind, signals), timestamp)

    def pending_kinds(self) -> tuple[SampleKind, ...]:
        """Kinds with a partial sample waiting for more frames."""
        return tuple(self._pending)

    def reset(self) -> None:
        """Drop every partial sample (each counted as incomplete)."""
        for kind in self._pending:
            self.incomplete[kind] += 1
        self._pending.clear()
