"""Frame codec: round trips through the DBC, E2E Profile 2 checks, rejections, sample assembly."""

from __future__ import annotations

import math

import can
import cantools
import pytest
from cantools.autosar import compute_profile2_crc
from hypothesis import given, settings
from hypothesis import strategies as st

from can_bridge.codec import (
    ORIENTATION_FIELDS,
    SIGNAL_MAP,
    BenchState,
    Codec,
    CommandSample,
    ControlMode,
    Decoded,
    Rejection,
    RejectionCounter,
    RejectReason,
    RunState,
    SampleAssembler,
    SampleKind,
    e2e,
    sample_counter,
)
from core.types import Command, ReferenceSample, VehiclePose
from dbc import DBC_PATH

CODEC = Codec()  # stateless use only (encode, quantize, decode_stateless)
NO_DEADLINE = settings(deadline=None, max_examples=60)  # never depend on wall-clock speed
FLOAT_SLACK = 1e-9  # float rounding of raw*scale at |value| <= 8.4e3 is ~1e-12; 1e-9 is ample


def _signal(kind: SampleKind, field: str) -> cantools.database.can.Signal:
    message_name, signal_name = SIGNAL_MAP[kind][field]
    return CODEC.message(message_name).get_signal_by_name(signal_name)


def _in_range(kind: SampleKind, field: str) -> st.SearchStrategy[float]:
    signal = _signal(kind, field)
    low, high = signal.minimum, signal.maximum
    if (kind, field) in ORIENTATION_FIELDS:  # orientations are wrapped, test the circle once
        low, high = -math.pi, math.pi
    return st.floats(low, high, allow_nan=False, allow_infinity=False)


def _half_step(kind: SampleKind, field: str) -> float:
    """Largest quantisation error of a field: half its DBC resolution (round to nearest)."""
    return _signal(kind, field).scale / 2 + FLOAT_SLACK


POSE_FIELDS = tuple(SIGNAL_MAP[SampleKind.POSE])
REFERENCE_FIELDS = tuple(SIGNAL_MAP[SampleKind.REFERENCE])
poses = st.builds(VehiclePose, **{f: _in_range(SampleKind.POSE, f) for f in POSE_FIELDS})
references = st.builds(
    ReferenceSample, **{f: _in_range(SampleKind.REFERENCE, f) for f in REFERENCE_FIELDS}
)
commands = st.builds(
    Command, _in_range(SampleKind.COMMAND, "steering_angle"), _in_range(SampleKind.COMMAND, "speed")
)
diagnostics = st.fixed_dictionaries(
    {
        **{f: _in_range(SampleKind.DIAGNOSTICS, f) for f in ("xe", "ye", "theta_e", "s1", "s2")},
        "status": st.integers(0, 255),
    }
)
counters = st.integers(0, e2e.COUNTER_MODULUS - 1)


def _decode_all(codec: Codec, frames: list[can.Message]) -> dict[str, Decoded]:
    decoded = {}
    for frame in frames:
        result = codec.decode(frame)
        assert isinstance(result, Decoded), result
        decoded[result.message_name] = result
    return decoded


def _assemble(codec: Codec, frames: list[can.Message]):
    assembler = SampleAssembler(codec)
    samples = [assembler.add(result) for result in _decode_all(codec, frames).values()]
    assert samples[:-1] == [None] * (len(samples) - 1)
    return samples[-1]


# --- round trips ------------------------------------------------------------------------------


@NO_DEADLINE
@given(poses, counters)
def test_pose_round_trip_is_the_quantized_pose(pose: VehiclePose, counter: int) -> None:
    frames = CODEC.encode_pose(pose, counter)
    assert [f.arbitration_id for f in frames] == [0x110, 0x111, 0x112]
    assert all(not f.is_extended_id and f.dlc == 8 and len(f.data) == 8 for f in frames)
    sample = _assemble(Codec(), frames)
    assert sample.kind is SampleKind.POSE and sample.counter == counter
    assert sample.value == CODEC.quantize_pose(pose)
    for field in POSE_FIELDS:
        error = abs(getattr(sample.value, field) - getattr(pose, field))
        assert error <= _half_step(SampleKind.POSE, field), field


@NO_DEADLINE
@given(references, counters)
def test_reference_round_trip_is_the_quantized_reference(ref: ReferenceSample, counter) -> None:
    sample = _assemble(Codec(), CODEC.encode_reference(ref, counter))
    assert sample.kind is SampleKind.REFERENCE and sample.counter == counter
    assert sample.value == CODEC.quantize_reference(ref)
    for field in REFERENCE_FIELDS:
        error = abs(getattr(sample.value, field) - getattr(ref, field))
        assert error <= _half_step(SampleKind.REFERENCE, field), field


@NO_DEADLINE
@given(commands, st.sampled_from(list(ControlMode)), counters)
def test_command_round_trip(cmd: Command, mode: ControlMode, counter: int) -> None:
    frame = CODEC.encode_command(cmd, mode, counter)
    sample = _assemble(Codec(), [frame])
    assert sample.value == CommandSample(CODEC.quantize_command(cmd), mode)
    assert abs(sample.value.command.steering_angle - cmd.steering_angle) <= _half_step(
        SampleKind.COMMAND, "steering_angle"
    )
    assert abs(sample.value.command.speed - cmd.speed) <= _half_step(SampleKind.COMMAND, "speed")


@NO_DEADLINE
@given(diagnostics, counters)
def test_diagnostics_round_trip(internals: dict[str, float], counter: int) -> None:
    sample = _assemble(Codec(), CODEC.encode_diagnostics(internals, counter))
    assert sample.value == CODEC.quantize_diagnostics(internals)
    assert sample.value["status"] == internals["status"]  # integers are exact
    for field in ("xe", "ye", "theta_e", "s1", "s2"):
        error = abs(sample.value[field] - internals[field])
        assert error <= _half_step(SampleKind.DIAGNOSTICS, field), field


@NO_DEADLINE
@given(st.integers(0, 2**32 - 1), st.sampled_from(list(RunState)), st.integers(1, 4095))
def test_bench_control_round_trip(sample_index: int, run_state: RunState, period_ms) -> None:
    frame = CODEC.encode_bench_control(sample_index, run_state, period_ms / 1000)
    sample = _assemble(Codec(), [frame])
    assert sample.counter == sample_index % 16
    assert sample.value.sample_index == sample_index and sample.value.run_state is run_state
    # the period is a multiple of the 1 ms resolution, so only float rounding remains
    assert sample.value.sample_period == pytest.approx(period_ms / 1000, abs=FLOAT_SLACK)
    assert isinstance(sample.value, BenchState)


@NO_DEADLINE
@given(poses, references, commands, diagnostics)
def test_quantize_is_idempotent(pose, ref, cmd, internals) -> None:
    assert CODEC.quantize_pose(CODEC.quantize_pose(pose)) == CODEC.quantize_pose(pose)
    quantized_ref = CODEC.quantize_reference(ref)
    assert CODEC.quantize_reference(quantized_ref) == quantized_ref
    assert CODEC.quantize_command(CODEC.quantize_command(cmd)) == CODEC.quantize_command(cmd)
    quantized_diag = CODEC.quantize_diagnostics(internals)
    assert CODEC.quantize_diagnostics(quantized_diag) == quantized_diag


def test_yaw_is_put_on_the_circle_not_rejected() -> None:
    pose = VehiclePose(x=0.0, y=0.0, yaw=1.5 * math.pi, speed=1.0)
    # 3 pi / 2 is -pi / 2 on the circle; error bound: half the 1e-4 rad resolution
    assert CODEC.quantize_pose(pose).yaw == pytest.approx(-0.5 * math.pi, abs=0.5e-4 + 1e-12)
    # pi itself is inside the DBC range [-3.1416, 3.1416]: it quantises to 3.1416 and stays
    at_pi = CODEC.quantize_pose(VehiclePose(x=0.0, y=0.0, yaw=math.pi, speed=1.0))
    assert at_pi.yaw == pytest.approx(3.1416, abs=1e-12)
    assert CODEC.quantize_pose(at_pi) == at_pi
    heading = CODEC.quantize_diagnostics({"xe": 0.0, "ye": 0.0, "theta_e": -4.0})["theta_e"]
    assert heading == pytest.approx(2.0 * math.pi - 4.0, abs=0.5e-4 + 1e-12)


def test_sample_counter_is_k_mod_16() -> None:
    assert [sample_counter(k) for k in (0, 15, 16, 33)] == [0, 15, 0, 1]
    with pytest.raises(ValueError):
        sample_counter(-1)


# --- encode errors ----------------------------------------------------------------------------


def test_out_of_range_raises_unless_saturated() -> None:
    too_fast = Command(steering_angle=0.0, speed=31.0)  # SpeedCmd max is 30 m/s
    with pytest.raises(ValueError, match="SpeedCmd"):
        CODEC.encode_command(too_fast, ControlMode.TRACKING, 0)
    assert CODEC.quantize_command(too_fast, saturate=True).speed == pytest.approx(30.0, abs=1e-9)
    far = VehiclePose(x=9000.0, y=0.0, yaw=0.0, speed=0.0)  # beyond +-8388.607 m
    with pytest.raises(ValueError, match="VehicleX"):
        CODEC.encode_pose(far, 0)
    assert CODEC.clamp("VehiclePose", {"VehicleX": 9000.0}) == {"VehicleX": 8388.607}


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, "1.0", None])
def test_non_finite_or_non_numeric_values_raise(bad) -> None:
    with pytest.raises(ValueError, match="speed"):
        CODEC.encode_pose(VehiclePose(x=0.0, y=0.0, yaw=0.0, speed=bad), 0)
    with pytest.raises(ValueError, match="VehicleSpeed"):
        CODEC.encode_signals(
            "VehicleMotion", {"VehicleYaw": 0.0, "VehicleSpeed": bad, "VehicleYawRate": 0.0}, 0
        )


def test_bad_counter_mode_and_missing_fields_raise() -> None:
    pose = VehiclePose(x=0.0, y=0.0, yaw=0.0, speed=0.0)
    for counter in (-1, 16, 1.0, True):
        with pytest.raises(ValueError, match="counter"):
            CODEC.encode_pose(pose, counter)
    with pytest.raises(ValueError, match="ControlMode"):
        CODEC.encode_command(Command(0.0, 0.0), 3, 0)  # no such mode in the VAL_ table
    with pytest.raises(ValueError, match="integer"):
        CODEC.encode_diagnostics({"xe": 0.0, "ye": 0.0, "theta_e": 0.0, "status": 1.5}, 0)
    with pytest.raises(ValueError, match="theta_e"):
        CODEC.encode_diagnostics({"xe": 0.0, "ye": 0.0}, 0)
    with pytest.raises(ValueError, match="unknown DBC message"):
        CODEC.encode_signals("NoSuchMessage", {}, 0)
    with pytest.raises(ValueError, match="cannot encode VehiclePose"):
        CODEC.encode_signals("VehiclePose", {"VehicleX": 0.0}, 0)  # VehicleY missing


def test_lyapunov_diagnostics_default_the_surfaces_to_zero() -> None:
    decoded = CODEC.quantize_diagnostics({"xe": 0.01, "ye": -0.02, "theta_e": 0.003, "v": 9.0})
    assert (decoded["s1"], decoded["s2"], decoded["status"]) == (0.0, 0.0, 0)


# --- E2E Profile 2 ----------------------------------------------------------------------------


def test_profile2_crc_is_crc8_autosar_over_payload_and_data_id() -> None:
    # CRC-8/AUTOSAR (poly 0x2F, init 0xFF, xorout 0xFF) of b"123456789" is 0xDF (CRC
    # catalogue check value); Profile 2 covers bytes 1.. and then the data ID byte.
    payload = b"\x00" + b"12345678"
    assert e2e.protect(payload, ord("9"))[0] == 0xDF
    assert e2e.crc_ok(e2e.protect(payload, ord("9")), ord("9"))
    frame = CODEC.encode_command(Command(0.1, 2.0), ControlMode.TRACKING, 5)
    assert frame.data[0] == compute_profile2_crc(bytes(frame.data), 16)
    assert frame.data[1] & 0x0F == 5


def test_e2e_rejects_bad_data_id_and_short_payload() -> None:
    for data_id in (-1, 256, 1.0):
        with pytest.raises(ValueError, match="data ID"):
            e2e.protect(b"\x00\x01", data_id)
    with pytest.raises(ValueError, match="at least 2 bytes"):
        e2e.protect(b"\x00", 1)
    assert not e2e.crc_ok(b"\x00", 1)


def _all_frames() -> list[can.Message]:
    return (
        CODEC.encode_pose(VehiclePose(1.0, -2.0, 0.3, 4.0, 0.1, 0.02), 7)
        + CODEC.encode_reference(ReferenceSample(1.0, -2.0, 0.3, 4.0, 0.1, 0.2, -0.1, 3.2), 7)
        + [CODEC.encode_command(Command(0.05, 4.0), ControlMode.TRACKING, 7)]
        + CODEC.encode_diagnostics({"xe": 0.01, "ye": 0.02, "theta_e": -0.001}, 7)
        + [CODEC.encode_bench_control(7, RunState.RUNNING, 0.1)]
    )


def _with_data(frame: can.Message, data: bytes | bytearray, **changes) -> can.Message:
    fields = dict(
        arbitration_id=frame.arbitration_id, is_extended_id=False, dlc=len(data), data=data
    )
    return can.Message(**{**fields, **changes})


def test_every_single_bit_flip_is_a_crc_rejection() -> None:
    """CRC-8 detects every 1-bit error, in the CRC byte, the counter or the data."""
    codec = Codec()  # CRC rejections leave the counter state alone, so one codec serves all
    for frame in _all_frames():
        for bit in range(64):
            data = bytearray(frame.data)
            data[bit // 8] ^= 1 << (bit % 8)
            result = codec.decode(_with_data(frame, data))
            assert isinstance(result, Rejection) and result.reason is RejectReason.CRC, bit


def test_frame_under_another_id_fails_its_crc() -> None:
    """The data ID ties a payload to its message: VehicleMotion bytes sent as 0x112 fail."""
    motion = CODEC.encode_pose(VehiclePose(1.0, 2.0, 0.1, 3.0), 0)[1]
    result = Codec().decode(_with_data(motion, motion.data, arbitration_id=0x112))
    assert isinstance(result, Rejection) and result.reason is RejectReason.CRC


def _command(counter: int) -> can.Message:
    return CODEC.encode_command(Command(0.0, 1.0), ControlMode.TRACKING, counter)


def _reasons(codec: Codec, frames: list[can.Message]) -> list[RejectReason | None]:
    results = [codec.decode(frame) for frame in frames]
    return [r.reason if isinstance(r, Rejection) else None for r in results]


def test_counter_repeat_and_jump_are_rejected_then_resynchronised() -> None:
    codec = Codec()
    sequence = [_command(c) for c in (9, 10, 10, 12, 13, 14, 15, 0)]
    assert _reasons(codec, sequence) == [
        None,  # first frame: accepted whatever its counter
        None,  # +1
        RejectReason.COUNTER,  # repeated
        RejectReason.COUNTER,  # jump of 2 > max_delta 1; resynchronised to 12
        None, None, None,  # 13, 14, 15
        None,  # 15 -> 0 wraps
    ]  # fmt: skip
    assert codec.rejections.as_dict()["counter"] == 2


def test_counter_gap_within_max_delta_is_accepted_and_counted_lost() -> None:
    codec = Codec(max_delta_counter=3)
    assert _reasons(codec, [_command(c) for c in (0, 3, 7)]) == [None, None, RejectReason.COUNTER]
    assert codec.tracker.frames_lost == 2


def test_counters_are_tracked_per_message() -> None:
    codec = Codec()
    pose_frames = CODEC.encode_pose(VehiclePose(0.0, 0.0, 0.0, 0.0), 4)
    assert _reasons(codec, [*pose_frames, _command(4)]) == [None] * 4


def _truncated(frame: can.Message) -> can.Message:
    return _with_data(frame, frame.data[:7])  # DLC 7 with 7 data bytes


def _short_payload(frame: can.Message) -> can.Message:
    return _with_data(frame, frame.data[:6], dlc=8)  # DLC 8 but only 6 data bytes


@pytest.mark.parametrize(
    ("make", "reason"),
    [
        (lambda f: _with_data(f, f.data, arbitration_id=0x7FF), RejectReason.UNKNOWN_ID),
        (lambda f: _with_data(f, f.data, is_extended_id=True), RejectReason.EXTENDED_ID),
        (lambda f: _with_data(f, b"", is_remote_frame=True, dlc=8), RejectReason.REMOTE),
        (lambda f: _with_data(f, f.data, is_error_frame=True), RejectReason.ERROR_FRAME),
        (lambda f: _with_data(f, f.data, is_fd=True), RejectReason.FD),
        (_truncated, RejectReason.LENGTH),
        (_short_payload, RejectReason.LENGTH),
    ],
)
def test_malformed_frames_are_rejected_by_reason(make, reason) -> None:
    codec = Codec()
    result = codec.decode(make(_command(1)))
    assert isinstance(result, Rejection) and result.reason is reason, result
    assert codec.rejections[reason] == 1 and codec.rejections.total() == 1
    assert codec.accepted.total() == 0


def _raw_frame(message_name: str, raw: dict[str, int], counter: int = 0) -> can.Message:
    """A frame with correct E2E built from raw values (bypassing the physical range check)."""
    message = CODEC.message(message_name)
    raw = {message_name + "_CRC": 0, message_name + "_Counter": counter, **raw}
    payload = message.encode(raw, scaling=False, strict=False)
    data_id = message.dbc.attributes["E2EDataID"].value
    return can.Message(
        arbitration_id=message.frame_id, is_extended_id=False, data=e2e.protect(payload, data_id)
    )


@pytest.mark.parametrize(
    ("message_name", "raw"),
    [
        ("ControlCommand", {"SteeringAngleCmd": 0, "SpeedCmd": 32767, "ControlMode": 1}),
        ("ControlCommand", {"SteeringAngleCmd": 20000, "SpeedCmd": 0, "ControlMode": 1}),
        ("ControlCommand", {"SteeringAngleCmd": 0, "SpeedCmd": 0, "ControlMode": 3}),
        ("BenchControl", {"SampleIndex": 1, "RunState": 1, "SamplePeriod": 0}),
        ("VehicleMotion", {"VehicleYaw": 32000, "VehicleSpeed": 0, "VehicleYawRate": 0}),
    ],
)
def test_raw_value_outside_the_physical_range_is_a_range_rejection(message_name, raw) -> None:
    codec = Codec()
    result = codec.decode(_raw_frame(message_name, raw))
    assert isinstance(result, Rejection) and result.reason is RejectReason.RANGE, result
    assert codec.rejections.as_dict() == {r.value: int(r is RejectReason.RANGE) for r in
                                          RejectReason}  # fmt: skip


def test_range_rejection_never_advances_the_counter() -> None:
    """Only a valid frame moves the E2E state: after a range failure with counter 1 the
    sender's next valid frame (1 again, or 2 after a loss) is judged against counter 0."""
    codec = Codec()
    bad = _raw_frame("ControlCommand", {"SteeringAngleCmd": 0, "SpeedCmd": 32767,
                                        "ControlMode": 1}, counter=1)  # fmt: skip
    assert _reasons(codec, [_command(0), bad, _command(1)]) == [None, RejectReason.RANGE, None]
    assert codec.tracker.last_valid(0x100) == 1


def test_rejection_counter_counts_by_reason() -> None:
    counter = RejectionCounter()
    for reason in (RejectReason.CRC, RejectReason.CRC, RejectReason.LENGTH):
        counter.add(reason)
    assert counter[RejectReason.CRC] == 2 and counter.total() == 3
    assert counter.as_dict()["length"] == 1 and set(counter.as_dict()) == {
        r.value for r in RejectReason
    }
    counter.clear()
    assert counter.total() == 0


def test_codec_needs_e2e_attributes_in_its_database() -> None:
    text = DBC_PATH.read_text().replace('BA_ "E2EDataID" BO_ 256 16;', "")
    with pytest.raises(ValueError, match="ControlCommand has no E2EDataID"):
        Codec(cantools.database.load_string(text, database_format="dbc"))


def test_reset_forgets_counters() -> None:
    codec = Codec()
    codec.decode(_command(3))
    codec.reset()
    assert codec.rejections.total() == 0
    assert isinstance(codec.decode(_command(3)), Decoded)  # first frame again


# --- sample assembly --------------------------------------------------------------------------


def _pose(k: int) -> VehiclePose:
    return VehiclePose(x=float(k), y=-float(k), yaw=0.01 * k, speed=1.0 + 0.1 * k)


def test_assembler_never_mixes_counters() -> None:
    codec = Codec()
    assembler = SampleAssembler(codec)
    a = CODEC.encode_pose(_pose(1), 1)
    b = CODEC.encode_pose(_pose(2), 2)
    # VehiclePose of sample 1, then the motion/steering of sample 2: no sample may form
    results = [assembler.add(CODEC.decode_stateless(f)) for f in (a[0], b[1], b[2], a[1])]
    assert results == [None] * 4
    assert assembler.incomplete[SampleKind.POSE] == 2  # sample 1, then sample 2
    sample = assembler.add(CODEC.decode_stateless(a[2]))
    assert sample is None  # a[1] started sample 1 anew: a[0] is gone
    sample = assembler.add(CODEC.decode_stateless(a[0]))
    assert sample.value == CODEC.quantize_pose(_pose(1)) and sample.counter == 1


@NO_DEADLINE
@given(st.lists(st.tuples(st.integers(0, 5), st.integers(0, 2)), min_size=1, max_size=40))
def test_assembled_samples_are_always_one_original(order: list[tuple[int, int]]) -> None:
    """Any interleaving or loss of frames yields only samples equal to a sent one."""
    frames = {k: CODEC.encode_pose(_pose(k), k) for k in range(6)}
    assembler = SampleAssembler(CODEC)
    for k, index in order:
        sample = assembler.add(CODEC.decode_stateless(frames[k][index]))
        if sample is not None:
            assert sample.value == CODEC.quantize_pose(_pose(sample.counter))
    assert sum(assembler.completed.values()) <= len(order) // 3


def test_assembler_rejects_messages_outside_every_sample_kind() -> None:
    decoded = Decoded("Unrelated", 0x7FE, {}, 0, 0.0)
    with pytest.raises(ValueError, match="no sample kind"):
        SampleAssembler(CODEC).add(decoded)


def test_all_frames_of_one_step_assemble_into_five_samples() -> None:
    codec = Codec()
    assembler = SampleAssembler(codec)
    samples = [assembler.add(r) for r in _decode_all(codec, _all_frames()).values()]
    kinds = [s.kind for s in samples if s is not None]
    assert kinds == [SampleKind.POSE, SampleKind.REFERENCE, SampleKind.COMMAND,
                     SampleKind.DIAGNOSTICS, SampleKind.BENCH]  # fmt: skip
    assert all(s.counter == 7 for s in samples if s is not None)
    assert assembler.pending_kinds() == ()


def test_one_sample_is_eleven_frames_plus_three_authenticator_pdus() -> None:
    """docs/can.md's bus-load figures: 11 frames per sample, each DBC message once (10 of the
    sample kinds and the ControllerSession announcement), and with authentication on the 3
    authenticator PDUs (the only other messages of no sample kind)."""
    from can_bridge.session import SESSION_MESSAGE

    per_kind = [CODEC.messages_of(kind) for kind in SampleKind]
    names = [name for names in per_kind for name in names]
    pdus = {layout.pdu.name for layout in CODEC.secured.values()}
    assert len(names) == len(set(names)) == 10 and len(pdus) == 3
    assert set(names) | pdus | {SESSION_MESSAGE} == {message.name for message in CODEC.db.messages}
    assert len(_all_frames()) == 10


def _raw_values(message_name: str) -> st.SearchStrategy[dict[str, int]]:
    """Any raw value each data signal's bits can hold, in range or not."""
    message = CODEC.message(message_name)
    strategies = {}
    for signal in message.signals:
        if signal.name.endswith(("_CRC", "_Counter")):
            continue
        if signal.is_signed:
            low, high = -(2 ** (signal.length - 1)), 2 ** (signal.length - 1) - 1
        else:
            low, high = 0, 2**signal.length - 1
        strategies[signal.name] = st.integers(low, high)
    return st.fixed_dictionaries(strategies)


@NO_DEADLINE
@given(st.data())
def test_decode_range_check_agrees_with_cantools_strict_encode(data) -> None:
    """A frame is accepted on decode exactly when cantools' strict encoder accepts its values."""
    message_name = data.draw(st.sampled_from([m.name for m in CODEC.db.messages]))
    frame = _raw_frame(message_name, data.draw(_raw_values(message_name)))
    result = CODEC.decode_stateless(frame)
    physical = CODEC.message(message_name).decode(bytes(frame.data), decode_choices=False)
    try:
        CODEC.message(message_name).assert_signals_encodable(physical, scaling=True)
        encodable = True
    except cantools.database.EncodeError:
        encodable = False
    assert isinstance(result, Decoded) == encodable
    if not encodable:
        assert result.reason is RejectReason.RANGE
