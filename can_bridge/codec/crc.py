"""CRC-8H2F of AUTOSAR E2E Profile 2, table-driven, the table computed from the polynomial.

CRC-8/AUTOSAR ("CRC8H2F"): polynomial 0x2F, initial value 0xFF, final XOR 0xFF, no reflection
(AUTOSAR Specification of CRC Routines, Crc_CalculateCRC8H2F). Profile 2 computes it over bytes
1..n-1 of the payload followed by the one-byte data ID and writes it to byte 0 -- exactly what
``cantools.autosar.compute_profile2_crc`` does (the tests hold the two equal on every message of
the DBC, every data ID and random payloads). Byte-wise CRC with a 256-entry table: one look-up
per byte instead of eight shift/XOR steps (crccheck's loop, which cantools uses).
"""

from __future__ import annotations

from collections.abc import Callable

POLYNOMIAL = 0x2F
INITIAL = 0xFF
FINAL_XOR = 0xFF

MIN_PAYLOAD_LENGTH = 2
"""Profile 2 needs byte 0 (CRC) and byte 1 (counter)."""

DATA_ID_MAX = 0xFF
"""The data ID is appended as a single byte."""


def _table(polynomial: int) -> tuple[int, ...]:
    """CRC of each single byte value (MSB first, no reflection), from the polynomial."""
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ polynomial) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return tuple(table)


TABLE = _table(POLYNOMIAL)


def crc8h2f(data: bytes | bytearray, crc: int = INITIAL) -> int:
    """CRC-8H2F of ``data`` (initial value ``crc``, final XOR applied)."""
    table = TABLE
    for byte in data:
        crc = table[crc ^ byte]
    return crc ^ FINAL_XOR


def check_data_id(data_id: int) -> None:
    """ValueError unless ``data_id`` is an int 0..255."""
    if isinstance(data_id, bool) or not isinstance(data_id, int):
        raise ValueError(f"E2E data ID must be an int, got {data_id!r}")
    if not 0 <= data_id <= DATA_ID_MAX:
        raise ValueError(f"E2E data ID {data_id} is outside 0..{DATA_ID_MAX}")


def profile2_crc(payload: bytes | bytearray, data_id: int) -> int:
    """Profile 2 CRC of ``payload`` (bytes 1.. then ``data_id``); byte 0 is not covered."""
    check_data_id(data_id)
    if len(payload) < MIN_PAYLOAD_LENGTH:
        raise ValueError(
            f"E2E Profile 2 needs at least {MIN_PAYLOAD_LENGTH} bytes, got {len(payload)}"
        )
    table = TABLE
    crc = INITIAL
    for byte in payload[1:]:
        crc = table[crc ^ byte]
    return table[crc ^ data_id] ^ FINAL_XOR


def protect(payload: bytes | bytearray, data_id: int) -> bytes:
    """Return ``payload`` with the Profile 2 CRC written to byte 0 (counter already in byte 1)."""
    return bytes([profile2_crc(payload, data_id)]) + bytes(payload[1:])


def crc_ok(payload: bytes | bytearray, data_id: int) -> bool:
    """True when byte 0 of ``payload`` is the Profile 2 CRC for ``data_id``; False if too short."""
    check_data_id(data_id)
    if len(payload) < MIN_PAYLOAD_LENGTH:
        return False
    return payload[0] == profile2_crc(payload, data_id)


def unrolled_profile2_crc(length: int, data_id: int) -> Callable[[bytes], int]:
    """``profile2_crc`` specialised to one payload length and data ID: one expression of
    ``length`` table look-ups (no loop), generated once per DBC message at load time."""
    check_data_id(data_id)
    if length < MIN_PAYLOAD_LENGTH:
        raise ValueError(f"E2E Profile 2 needs at least {MIN_PAYLOAD_LENGTH} bytes, got {length}")
    expression = str(INITIAL)
    for index in range(1, length):
        expression = f"T[{expression} ^ p[{index}]]"
    source = f"def crc(p):\n    return T[{expression} ^ {data_id}] ^ {FINAL_XOR}\n"
    namespace: dict[str, object] = {"T": TABLE}
    exec(compile(source, f"<crc8h2f length {length} data id {data_id}>", "exec"), namespace)
    return namespace["crc"]  # type: ignore[return-value]
