"""Controller instance identity: who answers the plant, and noticing when that changes.

Every answer of a controller node carries, after its ControlCommand, a ``ControllerSession``
frame (DBC 0x102, same alive counter; with authentication on followed by its SecOC PDU
``ControllerSessionAuth``): ``SessionId``, a random 32-bit identity drawn once per controller
instance (process), and ``SessionAge``, how many answers that instance sent before this one.

The plant (``SessionMonitor``) latches the first identity it sees. An announcement of another
identity -- a second controller on the bus, or a killed controller's successor -- or of the
latched one with an age that went back by more than the alive-counter window (a fresh process
that reuses an identity) is a *replacement*: counted, reported with the sample it was seen at,
and it ends the run ``faulted`` (``canloop.bench.end_reasons``). Commands are not chosen by
identity: what the plant applies still follows the E2E, SecOC and plausibility rules alone.

Why announcements skip the E2E alive-counter check: two controllers answering the same sample
send the same counter (and, with SecOC, the same freshness value), so the receiver's counter
state machine would reject whichever comes second as a repeat -- and a second controller that
always loses the race would never be seen. An announcement is state, not an event: repeating
it harms nothing. So the monitor runs the codec's stateless checks (format, id, DLC, CRC,
range) and, with a key, the MAC over a freshness value *not older* than the last accepted one
(``Authenticator.verify(accept_equal=True)``): a forged announcement (no key) is rejected as
``mac``, a replayed old one as ``freshness``, both counted in the plant's rejections. A
controller that never announces (an ECU of your own, ``canloop plant``) is not checked.
"""

from __future__ import annotations

import secrets
from dataclasses import dataclass, field

import can

from can_bridge.codec import Codec, Decoded, Rejection, RejectReason
from can_bridge.codec.e2e import COUNTER_MODULUS

SESSION_MESSAGE = "ControllerSession"
ID_SIGNAL = "SessionId"
AGE_SIGNAL = "SessionAge"
RESTART_MARGIN = COUNTER_MODULUS
"""An age that goes back by more than this many answers is a restart, not a late frame (an
older frame cannot be more than an alive-counter window late on a bus the E2E checks pass)."""


def new_session_id() -> int:
    """A random 32-bit controller identity (one per instance)."""
    return secrets.randbits(32)


def session_frames(codec: Codec, session_id: int, age: int, counter: int,
                   freshness: int) -> list[can.Message]:  # fmt: skip
    """The ControllerSession frame of one answer, and its SecOC PDU if ``codec`` has a key."""
    age_max = codec.compiled(SESSION_MESSAGE).limits[AGE_SIGNAL][1]
    frame = codec.encode_signals(SESSION_MESSAGE, {ID_SIGNAL: session_id,
                                                   AGE_SIGNAL: min(age, int(age_max))}, counter)
    return [frame, *codec.secure(frame, freshness)]


@dataclass
class SessionReport:
    """What the plant saw of controller identities (``bench.json``: ``controller_sessions``)."""

    latched: int | None = None
    announcements: int = 0
    replacements: list[str] = field(default_factory=list)
    """One line per replacement: the sample it was seen at, old and new identity."""
    replaced_at: list[int] = field(default_factory=list)
    ages: dict[int, int] = field(default_factory=dict)
    """Newest age announced per identity."""

    def announce(self, session_id: int, age: int, sample: int) -> str | None:
        """Record one verified announcement seen during ``sample``; the replacement line if
        it shows a replaced (or restarted) controller, else None (module docstring)."""
        self.announcements += 1
        previous = self.ages.get(session_id)
        self.ages[session_id] = age if previous is None else max(previous, age)
        if self.latched is None:
            self.latched = session_id
            return None
        if previous is None:
            line = (f"controller replaced at sample {sample}: session 0x{self.latched:08X} -> "
                    f"0x{session_id:08X} (age {age})")  # fmt: skip
        elif age + RESTART_MARGIN < previous:
            self.ages[session_id] = age
            line = (f"controller restarted at sample {sample}: session 0x{session_id:08X} age "
                    f"{previous} -> {age}")  # fmt: skip
        else:
            return None
        self.replacements.append(line)
        self.replaced_at.append(sample)
        return line

    def as_dict(self) -> dict[str, object]:
        return {
            "latched": None if self.latched is None else f"0x{self.latched:08X}",
            "announcements": self.announcements,
            "identities": [f"0x{i:08X}" for i in self.ages],
            "replacements": len(self.replacements),
            "replaced_at_samples": self.replaced_at,
        }


class SessionMonitor:
    """The plant's view of ControllerSession announcements (see the module doc).

    ``handles(frame_id)`` says which frames to pass to ``on_frame`` instead of the codec's
    ``decode``; rejections go into ``codec.rejections`` like every other rejected frame.
    """

    def __init__(self, codec: Codec) -> None:
        self.codec = codec
        self.report = SessionReport()
        self._frame_id = codec.message(SESSION_MESSAGE).frame_id
        self._layout = codec.secured.get(SESSION_MESSAGE)
        self._ids = frozenset({self._frame_id} | (
            {self._layout.pdu.frame_id} if self._layout is not None else set()))
        self._held: tuple[bytes, int, dict[str, float]] | None = None

    def handles(self, frame_id: int) -> bool:
        return frame_id in self._ids

    def on_frame(self, msg: can.Message, sample: int) -> None:
        """Check one ControllerSession (or its PDU) frame received during ``sample``."""
        decoded = self.codec.decode_stateless(msg)
        if isinstance(decoded, Rejection):
            self.codec.rejections.add(decoded.reason)
            return
        authenticator = self.codec.authenticator
        if decoded.frame_id == self._frame_id:
            if authenticator is None:
                self._announce(decoded, sample)
                return
            if self._held is not None:  # the previous one never got its PDU
                self.codec.rejections.add(RejectReason.UNAUTHENTICATED)
            self._held = (bytes(msg.data), decoded.counter, decoded.signals)
            return
        if authenticator is None or self._layout is None:
            return  # a PDU without a key to check it: nothing to learn
        held, self._held = self._held, None
        if held is None or held[1] != decoded.counter:
            self.codec.rejections.add(RejectReason.UNAUTHENTICATED)
            if held is not None:
                self.codec.rejections.add(RejectReason.UNAUTHENTICATED)
            return
        layout = self._layout
        truncated, mac = layout.pdu_fields(decoded.signals)
        verdict = authenticator.verify(self._frame_id, layout.secoc_data_id, held[0], truncated,
                                       layout.freshness_bits, mac, layout.mac_bits,
                                       accept_equal=True)  # fmt: skip
        if verdict is not None:
            self.codec.rejections.add(RejectReason.FRESHNESS if verdict == "stale"
                                      else RejectReason.MAC)  # fmt: skip
            return
        self._announce(Decoded(SESSION_MESSAGE, self._frame_id, held[2], held[1],
                               msg.timestamp), sample)  # fmt: skip

    def _announce(self, decoded: Decoded, sample: int) -> None:
        self.report.announce(int(decoded.signals[ID_SIGNAL]), int(decoded.signals[AGE_SIGNAL]),
                             sample)  # fmt: skip
