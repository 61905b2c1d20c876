"""Stops asked for by a signal (Ctrl-C, SIGTERM), taken where a step ends.

Python runs a signal handler between any two bytecodes. A KeyboardInterrupt raised there
lands wherever the run happens to be: between two appends of the recorder (its energy
rows then outnumber its times, and the interrupted result could not be written: "all the
input array dimensions ... must match"), or inside a compiled Newton solve, which then
returns "a result with an exception set" (a SystemError and a traceback; the CI run of
2026-12-22 failed on it). While a run is on, the handlers here only note the signal;
:meth:`Stops.check`, called once a world step (or a phase-I step) is done and recorded,
raises the KeyboardInterrupt that the run turns into ``status = "interrupted"``. A second
signal before that raises at once: a stop asked for twice is not kept waiting.
"""

from __future__ import annotations

import signal
import threading

#: The signals a run takes as a request to stop.
SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Stops:
    """The stop requests of one run, a context manager: inside it, SIGINT and SIGTERM are
    noted, outside the handlers before it are back. Off the main thread (where Python
    delivers no signals) it installs nothing and :meth:`check` never raises."""

    def __init__(self) -> None:
        self.asked: int | None = None
        self._previous: dict[int, object] = {}

    def __enter__(self) -> "Stops":
        if threading.current_thread() is threading.main_thread():
            for sig in SIGNALS:
                self._previous[sig] = signal.signal(sig, self._note)
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()

    def _note(self, signum: int, frame) -> None:
        if self.asked is not None:
            raise KeyboardInterrupt
        self.asked = signum

    def check(self) -> None:
        """Raise KeyboardInterrupt where a stop was asked for since the last check."""
        if self.asked is not None:
            self.asked = None
            raise KeyboardInterrupt
