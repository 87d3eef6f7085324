"""Say on stderr that the model is being compiled, while numba compiles (issue 12 item 2).

numba broadcasts a ``numba:compile`` event only on a cache miss (a real compile, never a cache
load), so a warm run prints nothing. While one is in progress a line goes to stderr after
`first_s` (1 s) and then every `every_s` (10 s), and one when compiling ends, whether or not
stderr is a terminal (the wait happens once per install; `--quiet` silences it).
"""
from __future__ import annotations

import contextlib
import sys
import threading
import time


class _Watch:
    def __init__(self, prog: str, stream, first_s: float, every_s: float):
        self.prog, self.stream, self.first_s, self.every_s = prog, stream, first_s, every_s
        self.depth = 0
        self.started = None  # time the current compile spell began
        self.total_s = 0.0
        self.last_said = None
        self.said = False
        self.name = ""
        self.lock = threading.Lock()
        self.stop = threading.Event()

    # numba.core.event.Listener interface
    def on_start(self, event):
        with self.lock:
            if self.depth == 0:
                self.started = time.monotonic()
            self.depth += 1
            disp = getattr(event, "data", None) or {}
            d = disp.get("dispatcher") if isinstance(disp, dict) else None
            self.name = getattr(getattr(d, "py_func", None), "__name__", "") or self.name

    def on_end(self, event):
        with self.lock:
            self.depth = max(0, self.depth - 1)
            if self.depth == 0 and self.started is not None:
                self.total_s += time.monotonic() - self.started
                self.started = None

    def notify(self, event):  # numba calls listeners with notify(event)
        from numba.core.event import EventStatus

        (self.on_start if event.status == EventStatus.START else self.on_end)(event)

    def say(self, text: str) -> None:
        try:
            print(f"ppclmp {self.prog}: {text}", file=self.stream, flush=True)
        except (OSError, ValueError):
            pass

    def loop(self) -> None:
        poll = max(0.02, min(0.25, self.first_s / 2, self.every_s / 4))
        while not self.stop.wait(poll):
            with self.lock:
                busy = self.depth > 0
                spell = time.monotonic() - self.started if busy else 0.0
                total = self.total_s + spell
                name = self.name
            if not busy:
                continue
            now = time.monotonic()
            if (not self.said and spell >= self.first_s) or (self.said and now - self.last_said >= self.every_s):
                first = not self.said
                self.said, self.last_said = True, now
                if first:
                    self.say("compiling the PPCLMP model with numba (once per install, cached afterwards; "
                             "`ppclmp warmup` does it ahead of time) …")
                else:
                    self.say(f"still compiling ({total:.0f} s so far{', now ' + name if name else ''}) …")


@contextlib.contextmanager
def compile_notice(prog: str, *, quiet: bool = False, stream=None, first_s: float = 1.0, every_s: float = 10.0):
    """While the block runs, report numba compiles on `stream` (stderr)."""
    if quiet:
        yield None
        return
    from numba.core import event as ev

    w = _Watch(prog, stream or sys.stderr, first_s, every_s)
    listener = _Listener(w)
    ev.register("numba:compile", listener)
    t = threading.Thread(target=w.loop, name="ppclmp-compile-notice", daemon=True)
    t.start()
    try:
        yield w
    finally:
        w.stop.set()
        t.join(timeout=1.0)
        ev.unregister("numba:compile", listener)
        if w.said:
            w.say(f"compiled in {w.total_s:.0f} s; later runs load it from the cache")


def _Listener(w: _Watch):
    from numba.core.event import Listener

    class L(Listener):
        def on_start(self, event):
            w.on_start(event)

        def on_end(self, event):
            w.on_end(event)

    return L()
