"""SIGTERM handled like Ctrl-C, for the command lines (``evaluate.py``, ``train.py``).

``kill`` and ``timeout`` send SIGTERM; turning it into :class:`KeyboardInterrupt` lets the
scripts' Ctrl-C paths run (workers stopped, nothing half-written, a training run's model saved).
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator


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
