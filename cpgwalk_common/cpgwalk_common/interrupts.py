"""Ctrl-C (SIGINT) that never cuts a block in two.

Python raises KeyboardInterrupt for SIGINT at whatever line the main thread is running,
so a node stopped by Ctrl-C can stop inside a callback between two statements that belong
together: the recorder, between writing a message into the bag and counting it (its
metadata.yaml then said one message fewer than the file held). :func:`install` makes
SIGINT raise as before, except inside :func:`uninterrupted` blocks, where it is held and
raised when the outermost block ends.

:func:`install` must run in the main thread, before ``rclpy.init``: rclpy's own SIGINT
handler (which wakes the executors) calls the handler it found, which is then this one.
"""

import signal

_state = {'depth': 0, 'held': False}


def _on_sigint(signum, frame):
    if _state['depth']:
        _state['held'] = True
        return
    raise KeyboardInterrupt


def install() -> None:
    """SIGINT raises KeyboardInterrupt, held back inside :func:`uninterrupted` blocks. A
    process started with SIGINT ignored (or handled otherwise) keeps that."""
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, _on_sigint)


class _Uninterrupted:
    """The block of :func:`uninterrupted` (one object, entered again and again: the
    recorder enters one per message)."""

    def __enter__(self):
        _state['depth'] += 1

    def __exit__(self, *exc):
        _state['depth'] -= 1
        if not _state['depth'] and _state['held']:
            _state['held'] = False
            raise KeyboardInterrupt
        return False


_BLOCK = _Uninterrupted()


def uninterrupted() -> _Uninterrupted:
    """A block a SIGINT does not interrupt: a KeyboardInterrupt it would have raised inside
    is raised as the (outermost) block ends, after its last statement."""
    return _BLOCK
