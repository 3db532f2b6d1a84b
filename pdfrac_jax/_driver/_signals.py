"""SIGINT and SIGTERM as a request to stop at the next chunk boundary."""

import contextlib
import signal
import threading


class StopRequest:
    """Set by the first SIGINT or SIGTERM while a run is in progress; a second SIGINT
    falls through to Python's KeyboardInterrupt (an escape hatch for a hung chunk)."""

    def __init__(self):
        self.signal_name: str | None = None

    def __bool__(self) -> bool:
        return self.signal_name is not None


@contextlib.contextmanager
def stop_on_signals():
    """Install the handlers for the duration of a run (main thread only: elsewhere
    Python allows no handlers, and the request simply never comes)."""
    request = StopRequest()
    if threading.current_thread() is not threading.main_thread():
        yield request
        return

    def handler(signum, frame):
        if request and signum == signal.SIGINT:
            raise KeyboardInterrupt
        request.signal_name = signal.Signals(signum).name

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield request
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
