"""SecOC-style authentication of ControlCommand and BenchControl (can_bridge/codec/secoc.py):
forged, replayed and stale frames are rejected by reason and never move any receiver state."""

from __future__ import annotations

import can
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from can_bridge.codec import (
    Authenticator,
    Codec,
    ControlMode,
    Decoded,
    Rejection,
    RejectReason,
    RunState,
    SecOCKey,
    SecOCKeyError,
    Skipped,
    load_key,
)
from can_bridge.codec.secoc import KEY_ENV, reconstruct_freshness
from core.types import Command

KEY = SecOCKey(bytes.fromhex("2b7e151628aed2a6abf7158809cf4f3c"), "test")  # RFC 4493's key
OTHER_KEY = SecOCKey(bytes(16), "other")


def _sender() -> Codec:
    return Codec(authenticator=Authenticator(KEY))


def _command(codec: Codec, k: int, speed: float = 1.0) -> list[can.Message]:
    frame = codec.encode_command(Command(0.01, speed), ControlMode.TRACKING, k % 16)
    return [frame, *codec.secure(frame, k)]


def _results(codec: Codec, frames: list[can.Message]) -> list[object]:
    return [codec.decode(frame) for frame in frames]


def _accepted(results: list[object]) -> list[Decoded]:
    return [r for r in results if isinstance(r, Decoded)]


def test_cmac_is_aes128_cmac_over_data_id_payload_and_freshness() -> None:
    """RFC 4493 example 2 (16-byte message): the MAC input is data id (2 bytes) || payload
    || freshness (8 bytes), so this split of the RFC's message must give the RFC's tag."""
    message = bytes.fromhex("6bc1bee22e409f96e93d7e117393172a")
    authenticator = Authenticator(KEY)
    tag = authenticator.mac(int.from_bytes(message[:2], "big"), message[2:8],
                            int.from_bytes(message[8:], "big"), 128)  # fmt: skip
    assert tag == 0x070A16B46B4D4144F79BDD9DD04A287C
    assert authenticator.mac(0x6BC1, message[2:8], int.from_bytes(message[8:], "big"), 32) == (
        0x070A16B4)  # truncation keeps the leading bits


def test_authenticated_commands_are_accepted_in_order() -> None:
    sender, receiver = _sender(), Codec(authenticator=Authenticator(KEY))
    for k in range(40):
        results = _results(receiver, _command(sender, k))
        assert isinstance(results[0], Skipped)  # held until its authenticator PDU
        (decoded,) = _accepted(results)
        assert decoded.message_name == "ControlCommand" and decoded.counter == k % 16
    assert receiver.rejections.total() == 0
    assert receiver.authenticator is not None
    assert receiver.authenticator.last_accepted(0x100) == 39


def test_a_forged_command_with_valid_e2e_is_rejected_and_costs_no_real_command() -> None:
    """The attacker knows the DBC: valid CRC and next counter, but no key."""
    sender, receiver = _sender(), Codec(authenticator=Authenticator(KEY))
    forger = Codec(authenticator=Authenticator(OTHER_KEY))
    assert len(_accepted(_results(receiver, _command(sender, 0)))) == 1
    forged = _results(receiver, _command(forger, 1, speed=29.0))
    assert isinstance(forged[-1], Rejection) and forged[-1].reason is RejectReason.MAC
    real = _results(receiver, _command(sender, 1))
    assert len(_accepted(real)) == 1  # the real frame with the same counter still goes through
    assert receiver.rejections.as_dict()["mac"] == 1 and receiver.rejections.total() == 1


def test_a_replayed_frame_pair_is_stale() -> None:
    sender, receiver = _sender(), Codec(authenticator=Authenticator(KEY))
    captured = _command(sender, 0)
    _results(receiver, captured)
    for k in range(1, 20):  # 16 samples later the alive counter matches again
        _results(receiver, _command(sender, k))
    replayed = _results(receiver, captured)
    assert isinstance(replayed[-1], Rejection) and replayed[-1].reason is RejectReason.FRESHNESS
    assert len(_accepted(_results(receiver, _command(sender, 20)))) == 1


def test_missing_or_orphan_authenticator_is_unauthenticated() -> None:
    sender, receiver = _sender(), Codec(authenticator=Authenticator(KEY))
    frame, pdu = _command(sender, 0)
    receiver.decode(frame)
    receiver.decode(frame)  # the first copy never got its PDU
    assert receiver.rejections.as_dict()["unauthenticated"] == 1
    orphan = Codec(authenticator=Authenticator(KEY)).decode(pdu)
    assert isinstance(orphan, Rejection) and orphan.reason is RejectReason.UNAUTHENTICATED


def test_a_pdu_of_another_counter_does_not_authenticate() -> None:
    sender, receiver = _sender(), Codec(authenticator=Authenticator(KEY))
    first, second = _command(sender, 0), _command(sender, 1)
    results = _results(receiver, [first[0], second[1]])
    assert isinstance(results[1], Rejection) and results[1].reason is RejectReason.UNAUTHENTICATED
    assert not _accepted(results)


def test_without_a_key_secured_frames_decode_and_pdus_are_skipped() -> None:
    """Replay of an authenticated log without its key: decoded, reported as not verified."""
    receiver = Codec()
    results = _results(receiver, _command(_sender(), 0))
    assert isinstance(results[0], Decoded) and isinstance(results[1], Skipped)
    assert receiver.skipped["ControlCommandAuth"] == 1 and receiver.rejections.total() == 0


def test_a_receiver_with_a_key_rejects_unauthenticated_senders() -> None:
    receiver = Codec(authenticator=Authenticator(KEY))
    frame = Codec().encode_command(Command(0.0, 1.0), ControlMode.TRACKING, 0)
    assert _sender().secure(frame, 0) and not Codec().secure(frame, 0)
    assert isinstance(receiver.decode(frame), Skipped)
    assert not receiver.accepted  # nothing reaches a controller without its MAC


def test_bench_control_is_secured_too() -> None:
    sender, receiver = _sender(), Codec(authenticator=Authenticator(KEY))
    frame = sender.encode_bench_control(5, RunState.FINISHED, 0.1)
    forged = Codec(authenticator=Authenticator(OTHER_KEY))
    results = _results(receiver, [frame, *forged.secure(frame, 5)])
    assert isinstance(results[1], Rejection) and results[1].reason is RejectReason.MAC
    (decoded,) = _accepted(_results(receiver, [frame, *sender.secure(frame, 5)]))
    assert decoded.signals["RunState"] == RunState.FINISHED


def test_freshness_never_repeats_on_the_sender() -> None:
    authenticator = Authenticator(KEY)
    assert [authenticator.next_freshness(1, hint) for hint in (0, 1, 1, 0, 7, 3)] == [
        0, 1, 2, 3, 7, 8]  # fmt: skip
    with pytest.raises(ValueError):
        authenticator.next_freshness(1, -1)


@settings(max_examples=200)
@given(st.integers(-1, 2**40), st.integers(1, 2**20), st.integers(1, 24))
def test_reconstruction_finds_the_smallest_newer_value(last: int, step: int, bits: int) -> None:
    """Within one window (2^bits values above the last accepted; from 0 for the first) the
    truncated value is unambiguous; beyond it the MAC fails (documented in docs/can.md)."""
    step = min(step, 1 << bits)
    value = last + step if last >= 0 else step - 1
    truncated = value % (1 << bits)
    assert reconstruct_freshness(last, truncated, bits) == value


def test_freshness_crosses_the_truncation_boundary() -> None:
    sender, receiver = _sender(), Codec(authenticator=Authenticator(KEY))
    for k in range(65530, 65545):
        assert len(_accepted(_results(receiver, _command(sender, k)))) == 1, k
    assert receiver.authenticator.last_accepted(0x100) == 65544


def test_keys_load_from_a_file_or_the_environment_and_never_show(tmp_path, monkeypatch) -> None:
    path = tmp_path / "key.hex"
    path.write_text("2b7e151628aed2a6abf7158809cf4f3c\n")
    key = load_key(path)
    assert key.value == KEY.value and "2b7e" not in repr(key) and "2b7e" not in repr(
        Authenticator(key))  # fmt: skip
    monkeypatch.setenv(KEY_ENV, "00" * 16)
    assert load_key().value == bytes(16)
    monkeypatch.setenv(KEY_ENV, "zz" * 16)
    with pytest.raises(SecOCKeyError, match=KEY_ENV) as info:
        load_key()
    assert "zz" not in str(info.value)
    path.write_text("00" * 8)
    with pytest.raises(SecOCKeyError, match="expected 16 bytes"):
        load_key(path)
    with pytest.raises(SecOCKeyError, match="cannot read"):
        load_key(tmp_path / "absent")
    monkeypatch.delenv(KEY_ENV)
    with pytest.raises(SecOCKeyError, match="no SecOC key"):
        load_key()


def test_reset_forgets_freshness() -> None:
    sender, receiver = _sender(), Codec(authenticator=Authenticator(KEY))
    _results(receiver, _command(sender, 3))
    receiver.reset()
    sender.reset()
    assert len(_accepted(_results(receiver, _command(sender, 0)))) == 1
