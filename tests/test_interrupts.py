"""Signals are taken between samples: a first SIGINT/SIGTERM only sets a flag."""

from __future__ import annotations

import os
import signal

import pytest

from core.interrupts import (
    check_interrupt,
    deferred_interrupts,
    interrupt_requested,
    interruptible,
    shielded,
    signals_received,
)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_first_signal_is_deferred_to_the_next_safe_point(sig: signal.Signals) -> None:
    with deferred_interrupts():
        check_interrupt()  # nothing pending: no exception
        os.kill(os.getpid(), sig)
        assert interrupt_requested()  # delivered, but nothing raised mid-"drain"
        with pytest.raises(KeyboardInterrupt):
            check_interrupt()
    assert not interrupt_requested()  # the block's end clears the flag


def test_second_signal_raises_at_once_inside_a_loop() -> None:
    with deferred_interrupts(), interruptible():
        os.kill(os.getpid(), signal.SIGTERM)
        with pytest.raises(KeyboardInterrupt, match="second"):
            os.kill(os.getpid(), signal.SIGTERM)


def test_further_signals_outside_a_loop_are_only_counted() -> None:
    with deferred_interrupts():
        for _ in range(5):
            os.kill(os.getpid(), signal.SIGINT)
        assert signals_received() == 5 and interrupt_requested()


def test_shielded_outside_deferred_raises_once_the_block_has_ended() -> None:
    done = []
    with pytest.raises(KeyboardInterrupt), shielded():
        os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGINT)
        done.append(True)
    assert done == [True]


def test_handlers_are_restored() -> None:
    before = signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)
    with deferred_interrupts():
        pass
    assert (signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)) == before
