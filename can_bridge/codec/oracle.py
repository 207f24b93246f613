"""cantools' own encode/decode, E2E CRC and range check: the reference of the compiled codec.

Each function does with cantools what ``compiled.CompiledMessage`` and ``Codec`` do with
generated code -- ``Message.encode`` / ``Message.decode``, ``cantools.autosar``'s Profile 2 CRC,
``Message.assert_signals_encodable`` for the range -- so the tests can hold the two equal and
the benchmarks can time them side by side. Not used on the bench's own data path.
"""

from __future__ import annotations

import can
import cantools
from cantools.autosar import apply_profile2_crc, check_profile2_crc

from can_bridge.codec.rejections import RejectReason
from can_bridge.codec.schema import COUNTER_SUFFIX, CRC_SUFFIX
from dbc import e2e_data_id

Message = cantools.database.can.Message


def encode(message: Message, signals: dict[str, float], counter: int) -> bytes:
    """Payload of ``message`` from physical data-signal values, CRC applied (cantools only);
    cantools' EncodeError if a value is outside its range."""
    data = {message.name + CRC_SUFFIX: 0, message.name + COUNTER_SUFFIX: counter, **signals}
    message.assert_signals_encodable(data, scaling=True)
    payload = message.encode(data, strict=False)
    protected = apply_profile2_crc(payload, e2e_data_id(message))
    assert protected is not None
    return bytes(protected)


def decode(message: Message, payload: bytes) -> tuple[int, dict[str, float]]:
    """(counter, physical data-signal values) of ``payload`` (cantools only)."""
    decoded = message.decode(payload, decode_choices=False, scaling=True)
    counter = int(decoded.pop(message.name + COUNTER_SUFFIX))  # type: ignore[union-attr]
    decoded.pop(message.name + CRC_SUFFIX)  # type: ignore[union-attr]
    return counter, decoded  # type: ignore[return-value]


def stateless_reason(db: cantools.database.can.Database, msg: can.Message) -> RejectReason | None:
    """The first stateless check ``msg`` fails, in the codec's order (None: all pass)."""
    if msg.is_error_frame:
        return RejectReason.ERROR_FRAME
    if msg.is_remote_frame:
        return RejectReason.REMOTE
    if msg.is_fd:
        return RejectReason.FD
    if msg.is_extended_id:
        return RejectReason.EXTENDED_ID
    try:
        message = db.get_message_by_frame_id(msg.arbitration_id)
    except KeyError:
        return RejectReason.UNKNOWN_ID
    if msg.dlc != message.length or len(msg.data) != message.length:
        return RejectReason.LENGTH
    payload = bytes(msg.data)
    if not check_profile2_crc(payload, e2e_data_id(message)):
        return RejectReason.CRC
    decoded = message.decode(payload, decode_choices=False, scaling=True)
    try:
        message.assert_signals_encodable(decoded, scaling=True)  # type: ignore[arg-type]
    except cantools.database.EncodeError:
        return RejectReason.RANGE
    return None
