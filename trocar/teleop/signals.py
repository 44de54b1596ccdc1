"""Ending a session cleanly on SIGINT / SIGTERM: an event that remembers why it was set."""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from typing import Protocol


class StopFlag(Protocol):
    """What ends a session at the next tick when set: a ``threading.Event`` (its ``reason``, when
    it has one, is recorded as ``stopped_by``)."""

    def is_set(self) -> bool: ...


class StopEvent(threading.Event):
    """An event that remembers why it was set (``reason``: ``SIGINT``, ``SIGTERM``...)."""

    reason = "stop"

    def stop(self, reason: str) -> None:
        self.reason = reason
        self.set()


@contextmanager
def stop_on_signals(
    event: StopEvent, signals: Iterable[signal.Signals] = (signal.SIGINT, signal.SIGTERM)
) -> Iterator[StopEvent]:
    """While inside, SIGINT and SIGTERM set ``event`` (the loop ends cleanly at the next tick)
    instead of interrupting; the previous handlers come back on exit. Only in the main thread."""
    if threading.current_thread() is not threading.main_thread():
        yield event
        return
    previous = {}
    for s in signals:
        previous[s] = signal.signal(
            s, lambda signum, _frame: event.stop(signal.Signals(signum).name)
        )
    try:
        yield event
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
