"""SIGINT and SIGTERM for long commands: stop the simulation, keep what was computed.

While a :class:`SignalGuard` is active, the first signal only records a stop request,
which the run polls (:func:`pinhop.experiments.paper.run_experiment`'s ``interrupt``) and
answers by stopping at its next step (and a first signal while the log is written lets it
finish); a second signal, or any signal while a figure or the playback is written,
raises ``KeyboardInterrupt`` at once (temporary files are removed by :mod:`pinhop.atomic`);
while the summary is written (``"summary"``) signals are only recorded, so the summary
always lands.
"""

from __future__ import annotations

import signal
import threading
from types import FrameType, TracebackType
from typing import Any

#: The signals handled.
HANDLED = (signal.SIGINT, signal.SIGTERM)


class SignalGuard:
    """Install the handlers for the ``with`` block; restore the previous ones after it."""

    def __init__(self) -> None:
        self.received: list[signal.Signals] = []
        self.mode = "simulating"
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> SignalGuard:
        if threading.current_thread() is not threading.main_thread():
            return self  # signals reach the main thread only: nothing to install
        for sig in HANDLED:
            self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        self.received.append(signal.Signals(signum))
        if self.mode == "writing" or (self.mode != "summary" and len(self.received) > 1):
            raise KeyboardInterrupt(signal.Signals(signum).name)

    def reason(self) -> str | None:
        """The first signal's name ("SIGINT", "SIGTERM"), None before any."""
        return self.received[0].name if self.received else None

    def phase(self, name: str) -> None:
        """Enter a phase: "simulating", "log", "summary" or any other output's name.

        While simulating and while the log is written a first signal is only recorded (the
        log is what a stopped run is for); while the summary is written every signal is;
        while any other output is written, a signal abandons it.
        """
        self.mode = name if name in ("simulating", "log", "summary") else "writing"

    @property
    def exit_code(self) -> int:
        """128 + the first signal's number (130 for SIGINT, 143 for SIGTERM)."""
        return 128 + int(self.received[0]) if self.received else 130
