"""SecOC-style authentication of secured messages: truncated AES-128-CMAC and freshness.

The DBC declares which messages are secured: an *authenticator PDU* A with the message
attribute ``SecOCSecuredMessage`` naming the secured message S and ``SecOCDataID`` (16 bit),
and two signals besides its E2E CRC and counter: ``A_Freshness`` (the low bits of the
freshness value) and ``A_MAC`` (the truncated MAC); their DBC lengths are the truncation
lengths. S and A carry the same alive counter; A follows S on the bus.

    MAC = AES-128-CMAC(key, SecOCDataID (2 bytes, big endian) || payload of S (all bytes,
          E2E CRC and counter included) || freshness value (8 bytes, big endian))
    A_MAC = the MAC's leading ``len(A_MAC)`` bits;  A_Freshness = freshness mod 2^len

Freshness value: the sample index the frame belongs to, or one more than the last value the
sender used if that is larger (``next_freshness``), so it strictly increases and a 64-bit
value cannot wrap within a run. The receiver reconstructs the full value from the truncated
one and the last value it accepted (AUTOSAR's freshness reconstruction: the smallest value
above the last accepted with those low bits), verifies the MAC over it and then accepts only
values above the last accepted. A replayed or stale frame verifies with an *older* value
(``stale``); anything else is a MAC failure. Neither touches any receiver state.

Keys: 16 bytes, as 32 hex digits in a file or in the environment variable
``CANLOOP_SECOC_KEY`` (``load_key``). A key is never printed: ``SecOCKey`` hides it in its
repr, and error messages name the source, never the value.
"""

from __future__ import annotations

import hmac
import os
from dataclasses import dataclass, field
from pathlib import Path

from cantools.database.can import Database
from cryptography.hazmat.primitives.ciphers import algorithms
from cryptography.hazmat.primitives.cmac import CMAC

from can_bridge.codec.compiled import CompiledMessage
from can_bridge.codec.schema import FRESHNESS_SUFFIX, MAC_SUFFIX

KEY_ENV = "CANLOOP_SECOC_KEY"
KEY_BYTES = 16
SECURED_ATTRIBUTE = "SecOCSecuredMessage"
DATA_ID_ATTRIBUTE = "SecOCDataID"
FRESHNESS_BYTES = 8
"""The full freshness value in the MAC input: 64 bits, big endian."""


class SecOCKeyError(ValueError):
    """A key that cannot be loaded; the message names the source, never the key."""


@dataclass(frozen=True)
class SecOCKey:
    """An AES-128 key; its repr never shows the bytes."""

    value: bytes = field(repr=False)
    source: str = "memory"

    def __post_init__(self) -> None:
        if len(self.value) != KEY_BYTES:
            raise SecOCKeyError(f"SecOC key from {self.source}: expected {KEY_BYTES} bytes, "
                            f"got {len(self.value)}")  # fmt: skip

    @classmethod
    def from_hex(cls, text: str, source: str) -> SecOCKey:
        try:
            value = bytes.fromhex(text.strip())
        except ValueError:
            message = f"SecOC key from {source}: not {2 * KEY_BYTES} hex digits"
            raise SecOCKeyError(message) from None
        return cls(value, source)


def load_key(path: str | Path | None = None, *, env: str = KEY_ENV) -> SecOCKey:
    """The SecOC key from ``path`` (a file holding 32 hex digits) or else from the environment
    variable ``env``; SecOCKeyError (a ValueError) if neither gives a valid key."""
    if path is not None:
        path = Path(path)
        try:
            text = path.read_text(encoding="ascii")
        except (OSError, UnicodeDecodeError) as error:
            reason = getattr(error, "strerror", None) or type(error).__name__
            raise SecOCKeyError(f"cannot read SecOC key file {path}: {reason}") from None
        return SecOCKey.from_hex(text, f"file {path}")
    text = os.environ.get(env)
    if text is None:
        raise SecOCKeyError(f"no SecOC key: give a key file or set {env}")
    return SecOCKey.from_hex(text, f"environment variable {env}")


@dataclass(frozen=True)
class SecuredLayout:
    """A secured message and its authenticator PDU, as the DBC declares them."""

    secured: CompiledMessage
    pdu: CompiledMessage
    secoc_data_id: int
    freshness_bits: int
    mac_bits: int
    freshness_index: int
    mac_index: int

    def pdu_values(self, freshness: int, mac: int) -> tuple[int, ...]:
        """The authenticator PDU's data-signal values (DBC order) for a full freshness value."""
        values = [0] * len(self.pdu.data_signals)
        values[self.freshness_index] = freshness & ((1 << self.freshness_bits) - 1)
        values[self.mac_index] = mac
        return tuple(values)

    def pdu_fields(self, signals: dict[str, float]) -> tuple[int, int]:
        """(truncated freshness, truncated MAC) from the PDU's decoded signals."""
        names = self.pdu.data_signals
        return int(signals[names[self.freshness_index]]), int(signals[names[self.mac_index]])


def secured_layouts(db: Database, compiled: dict[str, CompiledMessage]) -> dict[str, SecuredLayout]:
    """Secured message name -> layout, for every authenticator PDU of the DBC."""
    layouts: dict[str, SecuredLayout] = {}
    for message in db.messages:
        attributes = message.dbc.attributes if message.dbc is not None else {}
        secured_name = attributes.get(SECURED_ATTRIBUTE)
        if secured_name is None or not secured_name.value:
            continue
        secured_name = str(secured_name.value)
        pdu = compiled[message.name]
        if secured_name not in compiled or secured_name == message.name:
            raise ValueError(f"DBC message {message.name}: {SECURED_ATTRIBUTE} names no other "
                             f"message ({secured_name!r})")  # fmt: skip
        data_id = attributes.get(DATA_ID_ATTRIBUTE)
        if data_id is None:
            raise ValueError(f"DBC message {message.name} has no {DATA_ID_ATTRIBUTE} attribute")
        freshness_name, mac_name = message.name + FRESHNESS_SUFFIX, message.name + MAC_SUFFIX
        if set(pdu.data_signals) != {freshness_name, mac_name}:
            raise ValueError(f"DBC message {message.name}: an authenticator PDU carries exactly "
                             f"{freshness_name} and {mac_name} besides CRC and counter")
        for name in (freshness_name, mac_name):
            layout = pdu.layouts[name]
            if layout.conversion != "identity" or layout.signed:
                raise ValueError(f"DBC signal {message.name}.{name} must be unsigned, scale 1")
        mac_bits = pdu.layouts[mac_name].length
        if not 1 <= mac_bits <= 128:
            raise ValueError(f"DBC signal {message.name}.{mac_name}: 1..128 bits of the MAC")
        if secured_name in layouts:
            raise ValueError(f"DBC: {secured_name} has two authenticator PDUs")
        layouts[secured_name] = SecuredLayout(
            secured=compiled[secured_name], pdu=pdu, secoc_data_id=int(data_id.value),
            freshness_bits=pdu.layouts[freshness_name].length, mac_bits=mac_bits,
            freshness_index=pdu.data_signals.index(freshness_name),
            mac_index=pdu.data_signals.index(mac_name),
        )  # fmt: skip
    return layouts


def reconstruct_freshness(last: int, truncated: int, bits: int) -> int:
    """The smallest freshness value above ``last`` whose low ``bits`` are ``truncated``
    (``last`` = -1 before the first accepted value)."""
    if last < 0:
        return truncated
    modulus = 1 << bits
    candidate = (last - last % modulus) + truncated
    if candidate <= last:
        candidate += modulus
    return candidate


class Authenticator:
    """MACs and freshness state of one node (tx: values sent; rx: values accepted), keyed by
    the secured message's frame id."""

    def __init__(self, key: SecOCKey) -> None:
        self._cmac = CMAC(algorithms.AES(key.value))
        self.source = key.source
        self._sent: dict[int, int] = {}
        self._accepted: dict[int, int] = {}

    def __repr__(self) -> str:
        return f"Authenticator(key from {self.source})"

    def mac(self, data_id: int, payload: bytes, freshness: int, bits: int) -> int:
        """The leading ``bits`` bits of the AES-128-CMAC over data id, payload, freshness."""
        cmac = self._cmac.copy()
        cmac.update(data_id.to_bytes(2, "big") + payload
                    + freshness.to_bytes(FRESHNESS_BYTES, "big"))  # fmt: skip
        tag = int.from_bytes(cmac.finalize(), "big")
        return tag >> (128 - bits)

    def next_freshness(self, frame_id: int, hint: int) -> int:
        """The freshness value to send next for ``frame_id``: max(hint, last sent + 1)."""
        if hint.__class__ is not int or hint < 0:
            raise ValueError(f"freshness must be a non-negative int, got {hint!r}")
        value = max(hint, self._sent.get(frame_id, -1) + 1)
        if value >= 1 << (8 * FRESHNESS_BYTES):
            raise ValueError("freshness value exhausted (2^64)")
        self._sent[frame_id] = value
        return value

    def verify(self, frame_id: int, data_id: int, payload: bytes, truncated: int,
               freshness_bits: int, mac: int, mac_bits: int,
               accept_equal: bool = False) -> str | None:  # fmt: skip
        """None if the MAC verifies over the reconstructed, fresh value (then it becomes the
        last accepted); ``"stale"`` if it verifies only over an older value; else ``"mac"``.
        ``accept_equal``: the last accepted value itself is fresh too (a state announcement
        that several senders may make for one sample, ``can_bridge/session.py``)."""
        last = self._accepted.get(frame_id, -1)
        floor = last - 1 if accept_equal and last >= 0 else last
        candidate = reconstruct_freshness(floor, truncated, freshness_bits)
        width = (mac_bits + 7) // 8
        received = mac.to_bytes(width, "big")
        if hmac.compare_digest(self.mac(data_id, payload, candidate, mac_bits).to_bytes(
                width, "big"), received):  # fmt: skip
            self._accepted[frame_id] = candidate
            return None
        older = candidate - (1 << freshness_bits)  # the value with these bits at or below last
        if older >= 0 and hmac.compare_digest(self.mac(data_id, payload, older, mac_bits)
                                              .to_bytes(width, "big"), received):  # fmt: skip
            return "stale"
        return "mac"

    def last_accepted(self, frame_id: int) -> int | None:
        """The last freshness value accepted for ``frame_id`` (None before the first)."""
        return self._accepted.get(frame_id)

    def reset(self) -> None:
        """Forget every freshness value (start of a new run)."""
        self._sent.clear()
        self._accepted.clear()
