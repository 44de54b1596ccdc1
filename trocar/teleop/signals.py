"""Ending a session cleanly on SIGINT / SIGTERM: an event that remembers why it was set."""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager


class StopEvent(threading.Event):
    """An event that remembers why it was set (``reason``: ``SIGINT``, ``SIGTERM``...)."""

    reason = "stop"

    def stop(self, reason: str) -> None:
        self.reason = reason
        self.set()


@contextmanager
def stop_on_signals(event: StopEvent, signals=(signal.SIGINT, signal.SIGTERM)):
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
