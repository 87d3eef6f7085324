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
    return cli_main()
