"""The ``sintercal`` command line.

Each subcommand lives in :mod:`sintercal.commands` as a module with ``register(subparsers)``, which
adds its parser and sets ``func`` to a callable taking the parsed namespace and returning an exit code.
User errors (:class:`sintercal.errors.SintercalError`) are printed as one line, without a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

from . import __version__
from .commands import plain
from .errors import SintercalError

#: Subcommand modules under ``sintercal.commands``, in the order ``--help`` lists them.
COMMANDS = ("simulate", "raytrace", "absorption_fit", "export")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sintercal", description=plain(__doc__))
    parser.add_argument("--version", action="version", version=f"sintercal {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", required=True)
    for name in COMMANDS:
        try:
            module = importlib.import_module(f".commands.{name}", __package__)
        except ModuleNotFoundError as exc:
            if exc.name == f"{__package__}.commands.{name}":
                continue  # subcommand not installed in this build
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    try:
        return int(args.func(args) or 0)
    except SintercalError as exc:
        print(f"sintercal {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
