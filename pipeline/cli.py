"""The `ppclmp` command line: one sub-command per module `pipeline/cmd_<name>.py` (listed in
`pipeline/commands.py`).

Only the module of the command being run is imported, so `ppclmp --help`, `--version` and the
recording commands start without importing numba or scipy.integrate. A user's mistake (a bad
file, channel, argument or output path) ends in one line on stderr and exit status 2, never a
traceback; Ctrl-C at any moment ends with one line and exit status 130 (outputs: all or none).
"""
from __future__ import annotations

import argparse
import importlib
import sys

from .commands import COMMANDS
from .errors import UsageError  # noqa: F401  (re-exported for the command modules)
# at import, not in main(): a Ctrl-C landing in main()'s first statement would escape its handler
from .interrupt import caused_by_interrupt, hold_unraisable_interrupts


# Commands that run the numba model in this process (sweep compiles in its workers, with its own bar).
COMPILING = {"simulate", "run", "optimize", "periodic"}


def _version() -> str:
    try:
        from importlib.metadata import PackageNotFoundError, version

        return version("ppclmp")
    except (ImportError, PackageNotFoundError):  # running from a checkout that is not installed
        return "unknown (not installed)"


def _selected(argv: list[str]) -> str | None:
    """The sub-command named on the command line (the first word that is not an option)."""
    for a in argv:
        if a == "--":
            return None
        if not a.startswith("-"):
            return a if a in COMMANDS else None
    return None


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser; with `argv`, only the named command's module is imported and gets its full
    arguments (the others are listed by name and help). Without it, every command is loaded."""
    parser = argparse.ArgumentParser(prog="ppclmp", description="PPCLMP gait prediction from shank IMU logs and video keypoints",
                                     epilog="The first command that runs the model compiles it (a few minutes once per "
                                            "install; `ppclmp warmup` does it ahead of time).")
    parser.add_argument("--version", action="version", version=f"ppclmp {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    chosen = _selected(argv) if argv is not None else None
    for name, text in COMMANDS.items():
        if argv is None or name == chosen:
            importlib.import_module(f"pipeline.cmd_{name}").add_parser(sub)
        else:
            sub.add_parser(name, help=text, add_help=False)
    return parser


def _user_errors() -> tuple[type[BaseException], ...]:
    from fusion.errors import FusionError
    from ingest.errors import IngestError
    from model.errors import ModelInputError

    return (UsageError, IngestError, ModelInputError, FusionError, OSError)


def _describe(exc: BaseException) -> str:
    if isinstance(exc, OSError) and not isinstance(exc, (UsageError,)) and exc.strerror:
        where = exc.filename if exc.filename is not None else ""
        return f"{where}: {exc.strerror}" if where else exc.strerror
    return str(exc)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    command = _selected(argv) or "ppclmp"
    hold_unraisable_interrupts()
    try:
        args = build_parser(argv).parse_args(argv)
        if args.command in COMPILING:  # say so while numba compiles (first run after an install)
            from .compile_notice import compile_notice

            with compile_notice(args.command, quiet=getattr(args, "quiet", False)):
                return int(args.func(args) or 0)
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print(f"ppclmp {command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `ppclmp events … | head`: the reader left; not an error of ours
        import os

        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no second error at exit
        except (OSError, ValueError):
            pass
        return 0
    except Exception as exc:  # noqa: BLE001  (only the user's mistakes are caught; the rest re-raised)
        if caused_by_interrupt(exc):  # Ctrl-C inside an import surfaces as an ImportError
            print(f"ppclmp {command}: interrupted", file=sys.stderr)
            return 130
        try:
            user = _user_errors()
        except BaseException as inner:
            if caused_by_interrupt(inner):
                print(f"ppclmp {command}: interrupted", file=sys.stderr)
                return 130
            raise
        if not isinstance(exc, user):
            raise
        print(f"ppclmp {command}: error: {_describe(exc)}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
