"""Ctrl-C and SIGTERM held over a stretch that must not be cut, then delivered (trainbridge_ros/held_interrupts.py)."""

from __future__ import annotations

import os
import signal
import threading
import time

import pytest

from trainbridge_ros.held_interrupts import held_interrupts


class StoppedError(Exception):
    pass


def test_a_ctrl_c_inside_is_raised_once_the_stretch_has_ended():
    done = []
    with pytest.raises(KeyboardInterrupt):
        with held_interrupts():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)  # the handler has run by now: a KeyboardInterrupt here would skip the append
            done.append("stretch finished")
    assert done == ["stretch finished"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_sigterm_inside_reaches_the_handler_in_place_after_the_stretch():
    def on_term(signum: int, frame: object) -> None:
        raise StoppedError

    previous = signal.signal(signal.SIGTERM, on_term)
    try:
        done = []
        with pytest.raises(StoppedError):
            with held_interrupts():
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(0.05)
                done.append("stretch finished")
        assert done == ["stretch finished"] and signal.getsignal(signal.SIGTERM) is on_term
    finally:
        signal.signal(signal.SIGTERM, previous)


def test_without_a_signal_nothing_is_raised_and_the_handlers_are_restored():
    with held_interrupts():
        pass
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_off_the_main_thread_it_changes_nothing():
    seen = []

    def body() -> None:
        with held_interrupts():
            seen.append(signal.getsignal(signal.SIGINT))

    t = threading.Thread(target=body)
    t.start()
    t.join(5)
    assert seen == [signal.default_int_handler]
