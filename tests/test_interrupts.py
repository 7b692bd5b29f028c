"""Ctrl-C held back inside an ``uninterrupted`` block (cpgwalk_common.interrupts): the
recorder writes a message and counts it under one, so a SIGINT never leaves metadata.yaml
counting one message fewer than the bag file holds."""

import os
import signal

import pytest

from cpgwalk_common import interrupts


@pytest.fixture
def installed():
    old = signal.getsignal(signal.SIGINT)
    interrupts.install()
    yield
    signal.signal(signal.SIGINT, old)


def test_sigint_inside_a_block_is_raised_after_its_last_statement(installed):
    done = []
    with pytest.raises(KeyboardInterrupt):
        with interrupts.uninterrupted():
            done.append('written')
            os.kill(os.getpid(), signal.SIGINT)    # the handler runs right after this line
            for _ in range(1000):
                pass
            done.append('counted')
        done.append('after the block')             # not reached: raised as it ended
    assert done == ['written', 'counted']


def test_nested_blocks_raise_once_at_the_outermost_end(installed):
    done = []
    with pytest.raises(KeyboardInterrupt):
        with interrupts.uninterrupted():
            with interrupts.uninterrupted():
                os.kill(os.getpid(), signal.SIGINT)
                done.append('inner')
            done.append('outer')
    assert done == ['inner', 'outer']
    with interrupts.uninterrupted():               # nothing held over from before
        done.append('again')
    assert done[-1] == 'again'


def test_outside_a_block_sigint_raises_at_once(installed):
    done = []
    with pytest.raises(KeyboardInterrupt):
        os.kill(os.getpid(), signal.SIGINT)
        for _ in range(1000):
            pass
        done.append('not reached')
    assert done == []


def test_a_process_started_with_sigint_ignored_keeps_it_ignored():
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        interrupts.install()
        assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, old)
