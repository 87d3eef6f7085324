"""The `ppclmp` console script: Ctrl-C from the very first statement ends with one line and exit
status 130, imports included (pipeline.cli's own handling takes over once it is imported)."""
import os as _os
import signal as _signal
import sys as _sys

_ignored = _signal.getsignal(_signal.SIGINT) is _signal.SIG_IGN  # e.g. a background job: keep ignoring


def _early(signum, frame):  # before pipeline.cli is imported: nothing has been written yet
    _sys.stderr.write("ppclmp: interrupted\n")
    _sys.stderr.flush()
    _os._exit(130)


if not _ignored:
    _signal.signal(_signal.SIGINT, _early)


def main() -> int:
    try:
        from .cli import main as cli_main
    except BaseException as exc:  # pragma: no cover - only between the two handlers
        from .interrupt import caused_by_interrupt

        if not caused_by_interrupt(exc):
            raise
        print("ppclmp: interrupted", file=_sys.stderr)
        return 130
    if not _ignored:
        _signal.signal(_signal.SIGINT, _signal.default_int_handler)
    rc = None
    try:
        rc = cli_main()
    except KeyboardInterrupt:  # landed in the instant after the command's own handler let go
        pass
    finally:
        _after_the_command()
    if rc is None:
        print("ppclmp: interrupted", file=_sys.stderr)
        return 130
    return rc


def _after_the_command() -> None:
    """The command is done and its outputs are in place (or none are): a Ctrl-C from here on, in the
    interpreter's shutdown, is ignored, so the exit status is the command's own. Not a held signal:
    a signal mask is per thread, and while Python shuts down (it restores SIGINT's default action
    then) numba's or rerun's threads still take a Ctrl-C, and the process died of it (status -2)
    with every output written. SIG_IGN is left in place by Python's shutdown; SIGTERM still ends a
    shutdown that hangs."""
    if not _ignored:
        _signal.signal(_signal.SIGINT, _signal.SIG_IGN)
