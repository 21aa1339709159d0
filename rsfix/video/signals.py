"""Hold Ctrl-C and SIGTERM over the few statements that create a temporary file and record
who removes it.

A signal handler raises (``KeyboardInterrupt``; the CLI's ``Terminated``) at the next
bytecode boundary, which can fall after a temporary file exists and before its owner has
stored the path or the object that removes it: the file would then outlive the run. Inside
:func:`held_signals` a signal is recorded instead and delivered, to the handler that was
installed before, when the block ends, so the owner's own cleanup (``abort()``, a
``finally``) sees it like any other interrupt.
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType
from typing import Any

HELD = (signal.SIGINT, signal.SIGTERM)


def _deliver(handler: Any, signum: int, frame: FrameType | None) -> None:
    """Run what ``handler`` (a ``signal.getsignal`` value) would have done for ``signum``."""
    if callable(handler):
        handler(signum, frame)
    elif handler == signal.SIG_DFL:
        os.kill(os.getpid(), signum)  # the default action (termination), now that it is restored


@contextmanager
def held_signals(signums: tuple[int, ...] = HELD) -> Iterator[None]:
    """Defer ``signums`` until the block ends, then deliver the first that arrived.

    Only the main thread can install handlers (and only it runs them), so elsewhere this
    does nothing. Nested blocks deliver to the enclosing block, which delivers at its end.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[tuple[int, FrameType | None]] = []

    def hold(signum: int, frame: FrameType | None) -> None:
        caught.append((signum, frame))

    # A handler installed outside Python (getsignal -> None) cannot be restored: leave it alone.
    previous = {s: h for s in signums if (h := signal.getsignal(s)) is not None}
    for s in previous:
        signal.signal(s, hold)
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        if caught:
            signum, frame = caught[0]
            _deliver(previous[signum], signum, frame)
