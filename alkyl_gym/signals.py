"""SIGTERM handled like Ctrl-C, for the command lines (``evaluate.py``, ``train.py``), and a
Ctrl-C kept through a C solver that would swallow it (:func:`interrupt_kept`).

``kill`` and ``timeout`` send SIGTERM; turning it into :class:`KeyboardInterrupt` lets the
scripts' Ctrl-C paths run (workers stopped, nothing half-written, a training run's model saved).
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from typing import Any


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises ``KeyboardInterrupt`` (the main thread only: signal
    handlers cannot be set elsewhere, and there the block runs unchanged)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@contextlib.contextmanager
def interrupt_kept(hold: bool = True) -> Iterator[None]:
    """A Ctrl-C (or a SIGTERM made one) that arrives within the block is raised as
    ``KeyboardInterrupt`` when the block ends, whatever the block did with it: for a C solver
    that catches Python's interrupt and reports a failed solve instead (CasADi's IPOPT returns
    ``NonIpopt_Exception_Thrown``, or a ``SystemError`` with the exception set, and the run
    went on as though the solve had failed).

    ``hold``: the signal is only noted, and the block runs to its end (for a short block, one
    NMPC solve of milliseconds: the solver never sees it, and prints nothing); a second
    signal is raised at once. Otherwise the signal is raised into the block as usual, so that
    a long solve (the bound's: half a minute) stops now, and raised again after it.

    The main thread only; elsewhere, and for signals without a Python handler (ignored,
    default), the block runs unchanged."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    hit: list[int] = []
    previous: dict[int, Any] = {}

    def held(signum: int, frame: Any) -> None:
        hit.append(signum)
        if not hold or len(hit) > 1:
            previous[signum](signum, frame)

    for sig in (signal.SIGINT, signal.SIGTERM):
        handler = signal.getsignal(sig)
        if callable(handler):  # a Python handler (one that raises): SIG_IGN, SIG_DFL left alone
            previous[sig] = handler
            signal.signal(sig, held)
    try:
        yield
    except BaseException:
        if hit:  # what the block made of the interrupt (a SystemError, a solver's error)
            raise KeyboardInterrupt from None
        raise
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    if hit:
        raise KeyboardInterrupt
