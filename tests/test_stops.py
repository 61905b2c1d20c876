"""Stops asked for by a signal are taken where a step ends (debspring.spring.stops): a
KeyboardInterrupt raised by the handler anywhere could split the recorder's rows or land
inside a compiled solve (a SystemError; the CI run of 2026-12-22 failed on one)."""

import os
import signal

import numpy as np
import pytest

from debspring import load_scene
from debspring.spring import CardSpring, Interrupted
from debspring.spring.stops import Stops


def test_a_signal_is_noted_and_raised_at_the_check():
    before = signal.getsignal(signal.SIGTERM)
    with Stops() as stops:
        os.kill(os.getpid(), signal.SIGTERM)      # delivered at once, to this main thread
        assert stops.asked == signal.SIGTERM       # noted, nothing raised
        with pytest.raises(KeyboardInterrupt):
            stops.check()
        stops.check()                              # taken: the next check passes
    assert signal.getsignal(signal.SIGTERM) is before


def test_a_second_signal_before_the_check_raises_at_once():
    with Stops() as stops:
        os.kill(os.getpid(), signal.SIGINT)
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_run_interrupted_mid_flight_stops_after_a_whole_step():
    scene = load_scene("quick").replace(output={"render": False, "progress": False})
    steps = []

    def step(deck, wall):
        steps.append(deck.time)
        if len(steps) == 40:             # in phase II / III by then
            os.kill(os.getpid(), signal.SIGINT)
    with pytest.raises(Interrupted) as caught:
        CardSpring(scene, step_callback=step).run()
    partial = caught.value.partial
    assert partial.status == "interrupted"
    # the step in which the signal came was finished and recorded, and the next one
    # (41) ran to its end before the stop was taken; one energy row per recorded time
    assert len(steps) == 40
    assert len(partial.energy_times) == len(partial.energy) > 40
    assert partial.energy_times[-1] > steps[-1] == max(steps)
    assert np.all(np.isfinite(partial.energy))
    assert "interrupted at t = " in partial.message
