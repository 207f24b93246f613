"""The bench's frame codec, compiled from the DBC (see docs/can.md).

One thing per file:

- ``schema``      enums of the DBC's value tables, the domain field -> signal map, data types
- ``compiled``    per-message fast encode/decode generated from cantools' definitions
- ``crc``         table-driven CRC-8H2F of E2E Profile 2
- ``e2e``         the Profile 2 receiver's alive-counter state machine
- ``secoc``       SecOC-style authentication (truncated AES-128-CMAC, freshness)
- ``rejections``  why a frame was rejected, and the counts
- ``pipeline``    ``Codec``: the encode and receive pipelines
- ``assembler``   ``SampleAssembler``: frames -> complete samples
- ``oracle``      cantools' own encode/decode/CRC, the reference the tests hold it equal to
"""

from can_bridge.codec.assembler import SampleAssembler
from can_bridge.codec.pipeline import Codec
from can_bridge.codec.rejections import Rejection, RejectionCounter, RejectReason
from can_bridge.codec.schema import (
    COUNTER_SUFFIX,
    CRC_SUFFIX,
    DIAGNOSTIC_DEFAULTS,
    FRESHNESS_SUFFIX,
    INTEGER_FIELDS,
    MAC_SUFFIX,
    ORIENTATION_FIELDS,
    RANGE_SLACK,
    SIGNAL_MAP,
    BenchState,
    CommandSample,
    ControlMode,
    Decoded,
    DiagnosticStatus,
    RunState,
    Sample,
    SampleKind,
    SampleValue,
    Skipped,
    sample_counter,
)
from can_bridge.codec.secoc import Authenticator, SecOCKey, SecOCKeyError, load_key

__all__ = [
    "COUNTER_SUFFIX",
    "CRC_SUFFIX",
    "DIAGNOSTIC_DEFAULTS",
    "FRESHNESS_SUFFIX",
    "INTEGER_FIELDS",
    "MAC_SUFFIX",
    "ORIENTATION_FIELDS",
    "RANGE_SLACK",
    "SIGNAL_MAP",
    "Authenticator",
    "BenchState",
    "Codec",
    "CommandSample",
    "ControlMode",
    "Decoded",
    "DiagnosticStatus",
    "RejectReason",
    "Rejection",
    "RejectionCounter",
    "RunState",
    "Sample",
    "SampleAssembler",
    "SampleKind",
    "SampleValue",
    "SecOCKey",
    "SecOCKeyError",
    "Skipped",
    "load_key",
    "sample_counter",
]
