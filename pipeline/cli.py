"""The `ppclmp` command line: one sub-command per module `pipeline/cmd_<name>.py`.

Each command module provides ``add_parser(subparsers)`` (registering its arguments and setting
``func``) . A user's mistake (bad file, channel or argument) ends in one line on stderr and exit
status 2, never a traceback.
"""
from __future__ import annotations

import argparse
import importlib
import sys

from fusion.errors import FusionError
from ingest.errors import IngestError
from model.errors import ModelInputError

from .errors import UsageError  # noqa: F401  (re-exported for the command modules)

# Order is the order in `ppclmp --help`.
COMMANDS = ["simulate", "run", "inspect", "convert", "events", "sweep", "sensitivity", "optimize", "periodic"]

USER_ERRORS = (IngestError, ModelInputError, FusionError, FileNotFoundError, IsADirectoryError, PermissionError)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="ppclmp", description="PPCLMP gait prediction from shank IMU logs and video keypoints")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"pipeline.cmd_{name}").add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (UsageError, *USER_ERRORS) as exc:
        print(f"ppclmp {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"ppclmp {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
