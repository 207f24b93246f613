"""The AUTOSAR E2E Profile 2 receiver state machine (can_bridge/codec/e2e.py), rule by rule,
and through the codec: corrupt, out-of-range and stale frames never move the counter."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from can_bridge.codec import Codec, ControlMode, Decoded, Rejection, RejectReason
from can_bridge.codec.e2e import CounterStatus, CounterTracker
from core.types import Command

KEY = 0x100
S = CounterStatus


def _run(tracker: CounterTracker, counters: list[int]) -> list[CounterStatus]:
    return [tracker.check(KEY, counter) for counter in counters]


def test_first_frame_is_initial_and_a_step_of_one_ok() -> None:
    assert _run(CounterTracker(), [7, 8, 9]) == [S.INITIAL, S.OK, S.OK]


def test_repeated_frame_is_rejected_and_keeps_the_state() -> None:
    tracker = CounterTracker()
    assert _run(tracker, [3, 3, 4]) == [S.INITIAL, S.REPEATED, S.OK]
    assert tracker.last_valid(KEY) == 4


def test_wrong_sequence_does_not_move_the_expected_counter() -> None:
    tracker = CounterTracker()
    assert _run(tracker, [0, 1, 9]) == [S.INITIAL, S.OK, S.WRONG_SEQUENCE]
    assert tracker.last_valid(KEY) == 1
    assert _run(tracker, [2]) == [S.OK]  # the real sender's next frame is still in sequence


def test_each_injected_stale_frame_costs_no_real_frame() -> None:
    """A stale frame between every real one: every real frame accepted, every stale rejected."""
    tracker = CounterTracker()
    statuses = _run(tracker, [0] + [c for k in range(1, 40) for c in (k % 16, (k + 8) % 16)])
    assert statuses[0] is S.INITIAL
    assert all(status in (S.OK,) for status in statuses[1::2])
    assert all(status is S.WRONG_SEQUENCE for status in statuses[2::2])


def test_gap_within_max_delta_is_accepted_and_counted_lost() -> None:
    tracker = CounterTracker(max_delta=3)
    assert _run(tracker, [0, 3, 7]) == [S.INITIAL, S.OK_SOME_LOST, S.WRONG_SEQUENCE]
    assert tracker.frames_lost == 2 and tracker.last_valid(KEY) == 3


@pytest.mark.parametrize("sync_frames", [1, 2, 3, 5])
def test_resync_needs_n_consecutive_frames_after_the_wrong_sequence_one(sync_frames) -> None:
    tracker = CounterTracker(sync_frames=sync_frames)
    restarted = [(9 + i) % 16 for i in range(sync_frames + 2)]
    statuses = _run(tracker, [0, 1, *restarted])
    assert statuses[:2] == [S.INITIAL, S.OK]
    assert statuses[2 : 2 + sync_frames] == [S.WRONG_SEQUENCE] * sync_frames
    assert statuses[2 + sync_frames] is S.RESYNC
    assert statuses[3 + sync_frames] is S.OK
    assert tracker.last_valid(KEY) == restarted[-1]


def test_an_interrupted_chain_starts_over() -> None:
    tracker = CounterTracker(sync_frames=2)
    # 9, 10 continue each other; 4 breaks the chain; 5, 6 then resync from 4
    assert _run(tracker, [0, 9, 10, 4, 5, 6]) == [
        S.INITIAL, S.WRONG_SEQUENCE, S.WRONG_SEQUENCE, S.WRONG_SEQUENCE, S.WRONG_SEQUENCE,
        S.RESYNC]  # fmt: skip


def test_a_frame_in_sequence_with_the_last_valid_one_drops_the_chain() -> None:
    tracker = CounterTracker(sync_frames=2)
    assert _run(tracker, [0, 9, 1, 10, 11]) == [
        S.INITIAL, S.WRONG_SEQUENCE, S.OK, S.WRONG_SEQUENCE, S.WRONG_SEQUENCE]  # fmt: skip


def test_states_are_per_key_and_reset() -> None:
    tracker = CounterTracker()
    assert tracker.check(1, 5) is S.INITIAL and tracker.check(2, 9) is S.INITIAL
    tracker.reset(1)
    assert tracker.check(1, 0) is S.INITIAL and tracker.check(2, 10) is S.OK
    tracker.reset()
    assert tracker.last_valid(2) is None


@pytest.mark.parametrize(("max_delta", "sync_frames"), [(0, 1), (16, 1), (1, 0), (True, 1)])
def test_bad_configuration_is_refused(max_delta, sync_frames) -> None:
    with pytest.raises(ValueError):
        CounterTracker(max_delta, sync_frames)


@given(st.lists(st.integers(0, 15), min_size=1, max_size=80), st.integers(1, 15),
       st.integers(1, 4))  # fmt: skip
def test_only_accepted_frames_move_the_state(counters, max_delta, sync_frames) -> None:
    tracker = CounterTracker(max_delta, sync_frames)
    for counter in counters:
        before = tracker.last_valid(KEY)
        status = tracker.check(KEY, counter)
        after = tracker.last_valid(KEY)
        assert (after == counter) if status.accepted else (after == before)


# --- through the codec: stateless failures never reach the state machine ------------------------

CODEC = Codec()


def _command(counter: int):
    return CODEC.encode_command(Command(0.0, 1.0), ControlMode.TRACKING, counter)


def _reasons(codec: Codec, frames) -> list[RejectReason | None]:
    results = [codec.decode(frame) for frame in frames]
    return [r.reason if isinstance(r, Rejection) else None for r in results]


def test_crc_failure_never_advances_the_counter() -> None:
    codec = Codec()
    bad = _command(1)
    bad.data[0] ^= 0xFF
    assert _reasons(codec, [_command(0), bad, _command(1)]) == [None, RejectReason.CRC, None]


def test_stale_injected_frame_costs_no_real_command_in_the_codec() -> None:
    codec = Codec()
    frames = [_command(0), _command(1), _command(12), _command(2), _command(3)]
    assert _reasons(codec, frames) == [None, None, RejectReason.COUNTER, None, None]


def test_sync_frames_is_a_codec_option() -> None:
    codec = Codec(sync_frames=2)
    frames = [_command(c) for c in (0, 8, 9, 10, 11)]
    assert _reasons(codec, frames) == [None, RejectReason.COUNTER, RejectReason.COUNTER, None,
                                       None]  # fmt: skip
    assert isinstance(codec.decode(_command(12)), Decoded)
