"""Ctrl-C and SIGTERM stop a run the same way, and never while its summary is being written.

While a `StopSignals` is active, SIGINT and SIGTERM raise `KeyboardInterrupt` in the main
thread (Python's default for SIGTERM is to die at once, losing the summary). Inside
`StopSignals.deferred` a signal is only noted; it is raised when the block ends, so a
second Ctrl-C cannot cut the summary short. Outside the main thread (a Dask worker, say)
signals cannot be handled and nothing is installed.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType
from typing import Any

HANDLED = (signal.SIGINT, signal.SIGTERM)


class StopSignals:
    """SIGINT and SIGTERM as KeyboardInterrupt, deferrable (use as a context manager).

    Attributes
    ----------
    received : str or None
        Name of the first signal received ("SIGINT", "SIGTERM").
    """

    def __init__(self) -> None:
        self.received: str | None = None
        self._previous: dict[int, Any] = {}
        self._deferring = False
        self._pending = False

    def __enter__(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():
            for signum in HANDLED:
                self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous.clear()

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.received is None:
            self.received = signal.Signals(signum).name
        if self._deferring:
            self._pending = True
            return
        raise KeyboardInterrupt

    def hold(self) -> None:
        """From now on only note a signal (see `release`)."""
        self._deferring = True

    def release(self, raise_pending: bool = True) -> bool:
        """Stop holding; return whether a signal came meanwhile (raised with ``raise_pending``).

        Raises
        ------
        KeyboardInterrupt
            With ``raise_pending``, when a signal came while held.
        """
        self._deferring = False
        pending, self._pending = self._pending, False
        if pending and raise_pending:
            raise KeyboardInterrupt
        return pending

    @contextmanager
    def deferred(self) -> Iterator[None]:
        """Hold signals during the block; raise KeyboardInterrupt after it if one came."""
        self.hold()
        try:
            yield
        finally:
            self.release()
