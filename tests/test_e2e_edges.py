"""Edges of the E2E Profile 2 building blocks that the equivalence and receiver tests leave
open: the CRC's catalogue check value and table, the generated per-message CRC, argument
checks with their messages, and the alive-counter state machine step by step (max delta,
frames lost, chains and resync, wrap-around, reset). Written against surviving mutants
(docs/testing.md)."""

from __future__ import annotations

import itertools

import pytest
from cantools.autosar import compute_profile2_crc
from hypothesis import given
from hypothesis import strategies as st

from can_bridge.codec import crc
from can_bridge.codec.e2e import COUNTER_MODULUS, CounterStatus, CounterTracker

S = CounterStatus


def bitwise_crc8h2f(data: bytes) -> int:
    """CRC-8/AUTOSAR bit by bit (poly 0x2F, init 0xFF, xorout 0xFF): the catalogue definition."""
    value = 0xFF
    for byte in data:
        value ^= byte
        for _ in range(8):
            value = ((value << 1) ^ 0x2F) & 0xFF if value & 0x80 else (value << 1) & 0xFF
    return value ^ 0xFF


def test_crc_matches_the_catalogue_check_value() -> None:
    assert crc.crc8h2f(b"123456789") == 0xDF  # CRC-8/AUTOSAR "check" in the CRC catalogue
    assert crc.crc8h2f(b"") == 0x00  # init 0xFF, xorout 0xFF


def test_the_table_is_the_polynomial_bytewise() -> None:
    table = crc._table(crc.POLYNOMIAL)
    assert table == crc.TABLE and len(table) == 256
    for byte in range(256):
        assert table[byte] == bitwise_crc8h2f(bytes([byte ^ 0xFF])) ^ 0xFF
    assert crc._table(0x1D) != table  # the polynomial is used


@given(st.binary(max_size=16), st.integers(0, 255))
def test_crc8h2f_equals_the_bitwise_definition(data: bytes, start: int) -> None:
    assert crc.crc8h2f(data) == bitwise_crc8h2f(data)
    table_crc = start
    for byte in data:
        table_crc = crc.TABLE[table_crc ^ byte]
    assert crc.crc8h2f(data, start) == table_crc ^ 0xFF


@given(st.integers(2, 8), st.integers(0, 255), st.data())
def test_generated_crc_equals_the_loop_and_cantools(length: int, data_id: int,
                                                    data: st.DataObject) -> None:  # fmt: skip
    payload = data.draw(st.binary(min_size=length, max_size=length))
    generated = crc.unrolled_profile2_crc(length, data_id)
    expected = compute_profile2_crc(payload, data_id)
    assert generated(payload) == crc.profile2_crc(payload, data_id) == expected
    assert crc.crc_ok(crc.protect(payload, data_id), data_id)


@pytest.mark.parametrize("data_id", [0, 255])
def test_data_id_bounds_are_inclusive(data_id: int) -> None:
    payload = bytes(8)
    assert crc.profile2_crc(payload, data_id) == compute_profile2_crc(payload, data_id)
    assert crc.unrolled_profile2_crc(8, data_id)(payload) == crc.profile2_crc(payload, data_id)


@pytest.mark.parametrize(
    ("data_id", "message"),
    [(-1, r"^E2E data ID -1 is outside 0\.\.255$"), (256, r"^E2E data ID 256 is outside 0\.\.255$"),
     (True, r"^E2E data ID must be an int, got True$"),
     (1.0, r"^E2E data ID must be an int, got 1\.0$")],
)  # fmt: skip
def test_bad_data_ids_are_named(data_id: object, message: str) -> None:
    for call in (lambda: crc.check_data_id(data_id), lambda: crc.profile2_crc(bytes(8), data_id),
                 lambda: crc.crc_ok(bytes(8), data_id),
                 lambda: crc.unrolled_profile2_crc(8, data_id)):  # fmt: skip
        with pytest.raises(ValueError, match=message):
            call()  # type: ignore[no-untyped-call]


def test_payloads_shorter_than_two_bytes() -> None:
    assert crc.profile2_crc(bytes(2), 5) == compute_profile2_crc(bytes(2), 5)
    with pytest.raises(ValueError, match=r"^E2E Profile 2 needs at least 2 bytes, got 1$"):
        crc.profile2_crc(b"\x00", 5)
    with pytest.raises(ValueError, match=r"^E2E Profile 2 needs at least 2 bytes, got 1$"):
        crc.unrolled_profile2_crc(1, 5)
    assert crc.crc_ok(b"\x00", 5) is False
    two = crc.protect(b"\x00\x07", 5)
    assert crc.crc_ok(two, 5) and not crc.crc_ok(bytes([two[0] ^ 1, 7]), 5)


# --- the alive-counter state machine -------------------------------------------------------


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"max_delta": 0}, r"^max_delta 0 is outside 1\.\.15$"),
    ({"max_delta": 16}, r"^max_delta 16 is outside 1\.\.15$"),
    ({"max_delta": True}, r"^max_delta must be an int, got True$"),
    ({"max_delta": 1.0}, r"^max_delta must be an int, got 1\.0$"),
    ({"sync_frames": 0}, r"^sync_frames 0 is outside 1\.\.1000000$"),
    ({"sync_frames": 1_000_001}, r"^sync_frames 1000001 is outside 1\.\.1000000$"),
])  # fmt: skip
def test_tracker_arguments_are_checked(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        CounterTracker(**kwargs)


def test_tracker_defaults_and_bounds() -> None:
    tracker = CounterTracker()
    assert (tracker.max_delta, tracker.sync_frames, tracker.frames_lost) == (1, 1, 0)
    assert CounterTracker(max_delta=15, sync_frames=1_000_000).max_delta == 15


@pytest.mark.parametrize("counter", [-1, 16, 17, 33])
def test_out_of_range_counters_raise_before_and_after_the_first_frame(counter: int) -> None:
    tracker = CounterTracker()
    message = rf"^alive counter {counter} is outside 0\.\.15$"
    with pytest.raises(ValueError, match=message):
        tracker.check(1, counter)
    assert tracker.check(1, 0) is S.INITIAL
    with pytest.raises(ValueError, match=message):  # 17 = 1 mod 16 must not pass as "next"
        tracker.check(1, counter)
    assert tracker.last_valid(1) == 0


def run(tracker: CounterTracker, counters: list[int], key: int = 7) -> list[CounterStatus]:
    return [tracker.check(key, c) for c in counters]


def test_in_sequence_repeat_and_wrap_around() -> None:
    tracker = CounterTracker()
    assert run(tracker, [14, 15, 0, 0, 1]) == [S.INITIAL, S.OK, S.OK, S.REPEATED, S.OK]
    assert tracker.last_valid(7) == 1 and tracker.frames_lost == 0


def test_gaps_within_max_delta_count_the_frames_lost() -> None:
    tracker = CounterTracker(max_delta=3)
    assert run(tracker, [0, 2, 5, 6]) == [S.INITIAL, S.OK_SOME_LOST, S.OK_SOME_LOST, S.OK]
    assert tracker.frames_lost == 1 + 2
    assert run(tracker, [10]) == [S.WRONG_SEQUENCE]  # delta 4 > 3
    assert tracker.last_valid(7) == 6 and tracker.frames_lost == 3


def test_a_wrong_sequence_frame_does_not_move_the_expected_counter() -> None:
    tracker = CounterTracker()
    assert run(tracker, [0, 1, 9, 2, 3]) == [S.INITIAL, S.OK, S.WRONG_SEQUENCE, S.OK, S.OK]
    assert tracker.last_valid(7) == 3


@pytest.mark.parametrize("sync", [1, 2, 3])
def test_resync_needs_sync_frames_continuing_a_chain(sync: int) -> None:
    tracker = CounterTracker(sync_frames=sync)
    run(tracker, [0])
    chain = [8 + i for i in range(sync + 1)]  # 8, 9, ...: a new sequence
    statuses = run(tracker, chain)
    assert statuses == [S.WRONG_SEQUENCE] * sync + [S.RESYNC]
    assert tracker.last_valid(7) == chain[-1]
    assert run(tracker, [chain[-1] + 1]) == [S.OK]


def test_a_broken_chain_starts_again_and_a_valid_frame_clears_it() -> None:
    tracker = CounterTracker(sync_frames=2)
    run(tracker, [0])
    assert run(tracker, [8, 10, 11]) == [S.WRONG_SEQUENCE] * 3  # 8 -> 10 breaks the chain
    assert run(tracker, [12]) == [S.RESYNC]  # 10, 11, 12
    tracker = CounterTracker(sync_frames=2)
    run(tracker, [0])
    assert run(tracker, [8, 9, 1, 10]) == [S.WRONG_SEQUENCE, S.WRONG_SEQUENCE, S.OK,
                                           S.WRONG_SEQUENCE]  # fmt: skip
    assert run(tracker, [11, 12]) == [S.WRONG_SEQUENCE, S.RESYNC]


def test_keys_are_independent_and_reset_forgets() -> None:
    tracker = CounterTracker()
    assert [tracker.check(1, 0), tracker.check(2, 5), tracker.check(1, 1)] == [
        S.INITIAL, S.INITIAL, S.OK,
    ]  # fmt: skip
    tracker.reset(1)
    assert tracker.last_valid(1) is None and tracker.last_valid(2) == 5
    assert tracker.check(1, 9) is S.INITIAL
    tracker.reset(99)  # an unknown key is no error
    tracker.reset()
    assert tracker.last_valid(1) is None and tracker.last_valid(2) is None


def test_accepted_statuses() -> None:
    assert {s for s in S if s.accepted} == {S.INITIAL, S.OK, S.OK_SOME_LOST, S.RESYNC}


def test_every_step_from_every_counter() -> None:
    """Exhaustive over (last valid, received): the status is the delta's class."""
    for last, received in itertools.product(range(COUNTER_MODULUS), repeat=2):
        tracker = CounterTracker(max_delta=2)
        tracker.check(0, last)
        delta = (received - last) % COUNTER_MODULUS
        expected = (S.REPEATED if delta == 0 else S.OK if delta == 1 else
                    S.OK_SOME_LOST if delta == 2 else S.WRONG_SEQUENCE)  # fmt: skip
        assert tracker.check(0, received) is expected
        assert tracker.last_valid(0) == (last if expected in (S.REPEATED, S.WRONG_SEQUENCE)
                                         else received)  # fmt: skip


def test_counter_16_after_15_is_out_of_range_not_the_next_frame() -> None:
    tracker = CounterTracker()
    tracker.check(1, 15)
    with pytest.raises(ValueError, match=r"^alive counter 16 is outside 0\.\.15$"):
        tracker.check(1, 16)  # 16 - 15 = 1: the in-sequence shortcut must check the range


def test_an_accepted_frame_clears_the_candidate_chain() -> None:
    """After a frame accepted with a gap, a resync or in sequence, a wrong frame starts a new
    chain of one -- also the frame that would have continued the cleared chain (13 after 12),
    and counter 0."""
    for follower in (0, 13):
        gap = CounterTracker(max_delta=2, sync_frames=1)
        assert run(gap, [5, 12, 7, follower]) == [S.INITIAL, S.WRONG_SEQUENCE, S.OK_SOME_LOST,
                                                  S.WRONG_SEQUENCE]  # fmt: skip
        in_sequence = CounterTracker(sync_frames=1)
        assert run(in_sequence, [5, 12, 6, follower]) == [S.INITIAL, S.WRONG_SEQUENCE, S.OK,
                                                          S.WRONG_SEQUENCE]  # fmt: skip
    resync = CounterTracker(sync_frames=1)
    assert run(resync, [5, 12, 13, 0]) == [S.INITIAL, S.WRONG_SEQUENCE, S.RESYNC,
                                           S.WRONG_SEQUENCE]  # fmt: skip
