"""Ctrl-C between outputs: `deferred()` holds SIGINT while a block runs (moving finished outputs
into place) and raises KeyboardInterrupt after it, so an interrupt leaves all outputs or none."""
from __future__ import annotations

import contextlib
import signal
import threading


@contextlib.contextmanager
def deferred():
    """Run the block with SIGINT held; a Ctrl-C during it is raised as KeyboardInterrupt after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got: list[int] = []
    old = signal.signal(signal.SIGINT, lambda signum, frame: got.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
    if got:
        raise KeyboardInterrupt
