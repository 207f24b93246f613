"""The project DBC: strict loading, the pinned layout of every message, resolutions, E2E."""

from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

import cantools
import pytest

from can_bridge.codec import (
    COUNTER_SUFFIX,
    CRC_SUFFIX,
    FRESHNESS_SUFFIX,
    MAC_SUFFIX,
    SIGNAL_MAP,
    ControlMode,
    DiagnosticStatus,
    RunState,
    e2e,
)
from core.errors import CanloopError
from dbc import DBC_PATH, e2e_data_id, load_database, markdown_message_table

DOCS_CAN = Path(__file__).resolve().parents[1] / "docs" / "can.md"

# name: (frame id, DLC, sender, E2E data ID, signals)
# signal: (name, start bit, length, signed, scale, offset, min, max, unit)
EXPECTED_LAYOUT = {
    "BenchControl": (0x080, 8, "PlantGateway", 1, [
        ("BenchControl_CRC", 0, 8, False, 1, 0, 0, 255, ""),
        ("BenchControl_Counter", 8, 4, False, 1, 0, 0, 15, ""),
        ("SampleIndex", 16, 32, False, 1, 0, 0, 4294967295, ""),
        ("RunState", 48, 4, False, 1, 0, 0, 3, ""),
        ("SamplePeriod", 52, 12, False, 0.001, 0, 0.001, 4.095, "s"),
    ]),
    "BenchControlAuth": (0x081, 8, "PlantGateway", 2, [
        ("BenchControlAuth_CRC", 0, 8, False, 1, 0, 0, 255, ""),
        ("BenchControlAuth_Counter", 8, 4, False, 1, 0, 0, 15, ""),
        ("BenchControlAuth_Freshness", 16, 16, False, 1, 0, 0, 65535, ""),
        ("BenchControlAuth_MAC", 32, 32, False, 1, 0, 0, 4294967295, ""),
    ]),
    "ControlCommand": (0x100, 8, "Controller", 16, [
        ("ControlCommand_CRC", 0, 8, False, 1, 0, 0, 255, ""),
        ("ControlCommand_Counter", 8, 4, False, 1, 0, 0, 15, ""),
        ("SteeringAngleCmd", 16, 16, True, 0.0001, 0, -1.5708, 1.5708, "rad"),
        ("SpeedCmd", 32, 16, True, 0.001, 0, -5, 30, "m/s"),
        ("ControlMode", 48, 4, False, 1, 0, 0, 2, ""),
    ]),
    "ControlCommandAuth": (0x101, 8, "Controller", 17, [
        ("ControlCommandAuth_CRC", 0, 8, False, 1, 0, 0, 255, ""),
        ("ControlCommandAuth_Counter", 8, 4, False, 1, 0, 0, 15, ""),
        ("ControlCommandAuth_Freshness", 16, 16, False, 1, 0, 0, 65535, ""),
        ("ControlCommandAuth_MAC", 32, 32, False, 1, 0, 0, 4294967295, ""),
    ]),
    "ControllerSession": (0x102, 8, "Controller", 18, [
        ("ControllerSession_CRC", 0, 8, False, 1, 0, 0, 255, ""),
        ("ControllerSession_Counter", 8, 4, False, 1, 0, 0, 15, ""),
        ("SessionId", 16, 32, False, 1, 0, 0, 4294967295, ""),
        ("SessionAge", 48, 16, False, 1, 0, 0, 65535, ""),
    ]),
    "ControllerSessionAuth": (0x103, 8, "Controller", 19, [
        ("ControllerSessionAuth_CRC", 0, 8, False, 1, 0, 0, 255, ""),
        ("ControllerSessionAuth_Counter", 8, 4, False, 1, 0, 0, 15, ""),
        ("ControllerSessionAuth_Freshness", 16, 16, False, 1, 0, 0, 65535, ""),
        ("ControllerSessionAuth_MAC", 32, 32, False, 1, 0, 0, 4294967295, ""),
    ]),
    "VehiclePose": (0x110, 8, "PlantGateway", 32, [
        ("VehiclePose_CRC", 0, 8, False, 1, 0, 0, 255, ""),
        ("VehiclePose_Counter", 8, 4, False, 1, 0, 0, 15, ""),
        ("VehicleX", 16, 24, True, 0.001, 0, -8388.608, 8388.607, "m"),
        ("VehicleY", 40, 24, True, 0.001, 0, -8388.608, 8388.607, "m"),
    ]),
    "VehicleMotion": (0x111, 8, "PlantGateway", 33, [
        ("VehicleMotion_CRC", 0, 8, False, 1, 0, 0, 255, ""),
        ("VehicleMotion_Counter", 8, 4, False, 1, 0, 0, 15, ""),
        ("VehicleYaw", 16, 16, True, 0.0001, 0, -3.1416, 3.1416, "rad"),
        ("VehicleSpeed", 32, 16, True, 0.001, 0, -5, 30, "m/s"),
        ("VehicleYawRate", 48, 16, True, 0.0001, 0, -3.2768, 3.2767, "rad/s"),
    ]),
    "VehicleSteering": (0x112, 8, "PlantGateway", 34, [
        ("VehicleSteering_CRC", 0, 8, False, 1, 0, 0, 255, ""),
        ("VehicleSteering_Counter", 8, 4, False, 1, 0, 0, 15, ""),
        ("VehicleSteeringAngle", 16, 16, True, 0.0001, 0, -1.5708, 1.5708, "rad"),
    ]),
    "ReferencePosition": (0x120, 8, "ReferenceSource", 48, [
        ("ReferencePosition_CRC", 0, 8, False, 1, 0, 0, 255, ""),
        ("ReferencePosition_Counter", 8, 4, False, 1, 0, 0, 15, ""),
        ("RefX", 16, 24, True, 0.001, 0, -8388.608, 8388.607, "m"),
        ("RefY", 40, 24, True, 0.001, 0, -8388.608, 8388.607, "m"),
    ]),
    "ReferenceMotion": (0x121, 8, "ReferenceSource", 49, [
        ("ReferenceMotion_CRC", 0, 8, False, 1, 0, 0, 255, ""),
        ("ReferenceMotion_Counter", 8, 4, False, 1, 0, 0, 15, ""),
        ("RefYaw", 16, 16, True, 0.0001, 0, -3.1416, 3.1416, "rad"),
        ("RefSpeed", 32, 16, True, 0.001, 0, -5, 30, "m/s"),
        ("RefYawRate", 48, 16, True, 0.0001, 0, -3.2768, 3.2767, "rad/s"),
    ]),
    "ReferenceDerivatives": (0x122, 8, "ReferenceSource", 50, [
        ("ReferenceDerivatives_CRC", 0, 8, False, 1, 0, 0, 255, ""),
        ("ReferenceDerivatives_Counter", 8, 4, False, 1, 0, 0, 15, ""),
        ("RefAccel", 16, 14, True, 0.001, 0, -8.192, 8.191, "m/s2"),
        ("RefYawAccel", 30, 14, True, 0.001, 0, -8.192, 8.191, "rad/s2"),
        ("RefTime", 44, 20, False, 0.01, 0, 0, 10485.75, "s"),
    ]),
    "ControllerErrors": (0x300, 8, "Controller", 64, [
        ("ControllerErrors_CRC", 0, 8, False, 1, 0, 0, 255, ""),
        ("ControllerErrors_Counter", 8, 4, False, 1, 0, 0, 15, ""),
        ("LongitudinalError", 16, 16, True, 0.001, 0, -32.768, 32.767, "m"),
        ("LateralError", 32, 16, True, 0.001, 0, -32.768, 32.767, "m"),
        ("HeadingError", 48, 16, True, 0.0001, 0, -3.1416, 3.1416, "rad"),
    ]),
    "ControllerSurfaces": (0x301, 8, "Controller", 65, [
        ("ControllerSurfaces_CRC", 0, 8, False, 1, 0, 0, 255, ""),
        ("ControllerSurfaces_Counter", 8, 4, False, 1, 0, 0, 15, ""),
        ("SlidingSurface1", 16, 16, True, 0.001, 0, -32.768, 32.767, "m/s"),
        ("SlidingSurface2", 32, 16, True, 0.001, 0, -32.768, 32.767, "m/s"),
        ("ControllerStatus", 48, 8, False, 1, 0, 0, 255, ""),
    ]),
}  # fmt: skip

NODES = {"PlantGateway", "ReferenceSource", "Controller"}


@pytest.fixture(scope="module")
def db() -> cantools.database.can.Database:
    return load_database()


def test_loads_strict_with_nodes_bus_and_classic_frames(db) -> None:
    assert {node.name for node in db.nodes} == NODES
    (bus,) = db.buses
    assert bus.baudrate == 500_000
    assert db.dbc.attributes["BusType"].value == "CAN"
    for message in db.messages:
        assert message.frame_id < 0x800, message.name  # 11-bit identifier
        assert not message.is_extended_frame and not message.is_fd, message.name
        assert message.length == 8, message.name  # classic CAN, DLC 8
        assert message.senders[0] in NODES
        assert all(signal.byte_order == "little_endian" for signal in message.signals)


def test_every_message_layout_is_pinned(db) -> None:
    assert {message.name for message in db.messages} == set(EXPECTED_LAYOUT)
    for name, (frame_id, length, sender, data_id, signals) in EXPECTED_LAYOUT.items():
        message = db.get_message_by_name(name)
        assert (message.frame_id, message.length, message.senders) == (frame_id, length, [sender])
        assert e2e_data_id(message) == data_id
        actual = [
            (s.name, s.start, s.length, s.is_signed, s.scale, s.offset, s.minimum, s.maximum,
             s.unit or "")
            for s in message.signals
        ]  # fmt: skip
        assert actual == signals, name


def test_cycle_times_comments_and_receivers(db) -> None:
    for message in db.messages:
        assert message.cycle_time == 100, message.name  # Ts = 0.1 s (paper)
        assert message.comment, message.name
        for signal in message.signals:
            assert signal.comment, f"{message.name}.{signal.name}"
            assert signal.receivers and set(signal.receivers) <= NODES


def test_e2e_signals_follow_profile2(db) -> None:
    data_ids = [e2e_data_id(message) for message in db.messages]
    assert len(set(data_ids)) == len(data_ids)  # a frame under a wrong id fails its CRC
    assert all(data_id is not None and 0 <= data_id <= e2e.DATA_ID_MAX for data_id in data_ids)
    for message in db.messages:
        crc = message.get_signal_by_name(message.name + CRC_SUFFIX)
        counter = message.get_signal_by_name(message.name + COUNTER_SUFFIX)
        assert (crc.start, crc.length, crc.is_signed) == (0, 8, False)  # byte 0
        assert (counter.start, counter.length, counter.is_signed) == (8, 4, False)  # byte 1 low
        assert 2**counter.length == e2e.COUNTER_MODULUS
        data = [s for s in message.signals if s not in (crc, counter)]
        assert all(signal.start >= 16 for signal in data)  # bytes 2..7 carry the data


def test_physical_ranges_fit_the_raw_bits(db) -> None:
    """min and max encode to raw values inside the signal's bits: nothing can wrap."""
    for message in db.messages:
        for signal in message.signals:
            raw_low = signal.conversion.numeric_scaled_to_raw(signal.minimum)
            raw_high = signal.conversion.numeric_scaled_to_raw(signal.maximum)
            if signal.is_signed:
                bounds = (-(2 ** (signal.length - 1)), 2 ** (signal.length - 1) - 1)
            else:
                bounds = (0, 2**signal.length - 1)
            assert bounds[0] <= raw_low < raw_high <= bounds[1], f"{message.name}.{signal.name}"


def test_resolutions_meet_the_paper_needs(db) -> None:
    """Position <= 1 mm over >= 5 km, angles <= 1e-4 rad, speeds <= 0.01 m/s (issue 4)."""
    position_signals = ["VehicleX", "VehicleY", "RefX", "RefY"]
    angle_signals = ["VehicleYaw", "RefYaw", "HeadingError", "SteeringAngleCmd",
                     "VehicleSteeringAngle"]  # fmt: skip
    speed_signals = ["VehicleSpeed", "RefSpeed", "SpeedCmd"]
    signals = {s.name: s for message in db.messages for s in message.signals}
    for name in position_signals:
        assert signals[name].scale <= 1e-3 and signals[name].unit == "m"
        assert signals[name].minimum <= -5000 and signals[name].maximum >= 5000
    for name in angle_signals:
        assert signals[name].scale <= 1e-4 and signals[name].unit == "rad"
    for name in ("VehicleYaw", "RefYaw", "HeadingError"):  # a wrapped orientation fits
        assert signals[name].minimum <= -math.pi and signals[name].maximum >= math.pi
    for name in ("SteeringAngleCmd", "VehicleSteeringAngle"):  # any atan(l w / v) fits
        assert signals[name].maximum >= math.pi / 2 and signals[name].minimum <= -math.pi / 2
    for name in speed_signals:
        assert signals[name].scale <= 0.01 and signals[name].unit == "m/s"
        assert signals[name].maximum >= 25.0  # vehicle top speed (NOTES.md)


def test_value_tables_match_the_enums(db) -> None:
    mode = db.get_message_by_name("ControlCommand").get_signal_by_name("ControlMode")
    run_state = db.get_message_by_name("BenchControl").get_signal_by_name("RunState")
    assert {int(raw): str(name) for raw, name in mode.choices.items()} == {
        0: "Off", 1: "Tracking", 2: "SafeStop"
    }
    assert [member.value for member in ControlMode] == sorted(int(raw) for raw in mode.choices)
    assert mode.maximum == max(ControlMode)
    assert {int(raw) for raw in run_state.choices} == {member.value for member in RunState}


def test_status_bits_are_documented_in_the_dbc(db) -> None:
    status = db.get_message_by_name("ControllerSurfaces").get_signal_by_name("ControllerStatus")
    documented = dict(re.findall(r"bit(\d) ([a-z/ -]+?)(?:[,;(]|$)", status.comment))
    assert len(documented) == len(DiagnosticStatus)
    for flag in DiagnosticStatus:
        bit = flag.value.bit_length() - 1
        described = documented[str(bit)].replace("-", " ").replace("/", " ").split()
        assert set(flag.name.lower().split("_")) <= set(described), (flag, described)


def test_signal_map_covers_every_data_signal(db) -> None:
    from can_bridge.session import AGE_SIGNAL, ID_SIGNAL, SESSION_MESSAGE

    mapped = {pair for fields in SIGNAL_MAP.values() for pair in fields.values()}
    mapped |= {(SESSION_MESSAGE, ID_SIGNAL), (SESSION_MESSAGE, AGE_SIGNAL)}  # session.py's own
    for message in db.messages:
        for signal in message.signals:
            if signal.name.endswith((CRC_SUFFIX, COUNTER_SUFFIX, FRESHNESS_SUFFIX, MAC_SUFFIX)):
                continue  # E2E and SecOC signals are the codec's, not a sample's
            assert (message.name, signal.name) in mapped, signal.name


def test_cantools_dump_is_clean() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "cantools", "dump", str(DBC_PATH)],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert result.returncode == 0 and result.stderr == ""
    for name in EXPECTED_LAYOUT:
        assert f"Name:           {name}" in result.stdout


def test_missing_or_broken_dbc_is_a_one_line_error(tmp_path) -> None:
    with pytest.raises(CanloopError, match="not found"):
        load_database(tmp_path / "absent.dbc")
    broken = tmp_path / "broken.dbc"
    broken.write_text('VERSION ""\nBO_ 272 Pose: 8 Nobody\n SG_ X : 0|99@1+ (1,0) [0|1] "" X\n')
    with pytest.raises(CanloopError, match="cannot load DBC") as info:
        load_database(broken)
    assert "\n" not in str(info.value)


def test_markdown_table_lists_every_message_and_signal(db) -> None:
    table = markdown_message_table(db)
    rows = [line for line in table.splitlines() if line.startswith("| ")]
    n_signals = sum(len(message.signals) for message in db.messages)
    assert len(rows) == 2 + len(db.messages) + n_signals  # two header rows
    assert "| 0x110 | VehiclePose | 8 | PlantGateway | Controller | 100 | 32 |" in table
    assert "| VehiclePose | VehicleX | 16 | 24 | yes | 0.001 | 0 | -8388.608 | 8388.607 | m |" in (
        table
    )


def test_docs_embed_the_generated_table() -> None:
    assert markdown_message_table() in DOCS_CAN.read_text(encoding="utf-8")


SECURED = {"BenchControl": ("BenchControlAuth", 128), "ControlCommand": ("ControlCommandAuth", 256),
           "ControllerSession": ("ControllerSessionAuth", 258)}


def test_secured_messages_have_one_authenticator_pdu_each(db) -> None:
    """SecOC (docs/can.md): the commands that steer the plant and the run state are secured;
    the authenticator PDU follows its message's sender and receivers and has its own ids."""
    from can_bridge.codec import Codec

    layouts = Codec(db).secured
    assert set(layouts) == set(SECURED)
    for secured, (pdu_name, secoc_data_id) in SECURED.items():
        layout = layouts[secured]
        pdu, message = db.get_message_by_name(pdu_name), db.get_message_by_name(secured)
        assert layout.pdu.name == pdu_name and layout.secoc_data_id == secoc_data_id
        assert pdu.frame_id == message.frame_id + 1 and pdu.senders == message.senders
        assert (layout.freshness_bits, layout.mac_bits) == (16, 32)
        receivers = {node for signal in message.signals for node in signal.receivers}
        assert {node for signal in pdu.signals for node in signal.receivers} == receivers
