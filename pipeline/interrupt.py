"""Ctrl-C between outputs: `deferred()` holds SIGINT while a block runs (moving finished outputs
into place) and raises KeyboardInterrupt after it, so an interrupt leaves all outputs or none."""
from __future__ import annotations

import _thread
import contextlib
import signal
import sys
import threading
import time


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


def caused_by_interrupt(exc: BaseException | None) -> bool:
    """True when `exc` is a KeyboardInterrupt or was raised while handling one.

    A Ctrl-C that lands inside a module's initialisation (numba, llvmlite, scipy) comes out as an
    ImportError ("initialization failed") whose context is the KeyboardInterrupt: still a Ctrl-C."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def _interrupt_main_soon(delay_s: float = 0.02) -> None:
    time.sleep(delay_s)
    _thread.interrupt_main()


def hold_unraisable_interrupts() -> None:
    """A Ctrl-C inside a callback Python cannot raise from (importlib's weakref callbacks) would be
    printed as 'Exception ignored in ...' with a traceback and then lost; deliver it to the main
    thread instead, where the command's handler turns it into one line and exit status 130."""
    default = sys.unraisablehook
    if getattr(default, "_ppclmp", False):  # already installed (main() called again in-process)
        return

    def hook(unraisable):
        if isinstance(unraisable.exc_value, KeyboardInterrupt):
            if threading.current_thread() is threading.main_thread():
                # Tripped here, the signal would be handled at the hook's next bytecode and raised
                # inside the hook itself ("Exception ignored in sys.unraisablehook"); trip it from
                # a helper thread once the hook has returned to the interrupted code.
                threading.Thread(target=_interrupt_main_soon, daemon=True).start()
            else:
                _thread.interrupt_main()
            return
        default(unraisable)

    hook._ppclmp = True
    sys.unraisablehook = hook
