"""The ``auvplan`` console script.

One subcommand per kind of :data:`service.registry.KINDS` that names a ``cli``
(``decoupling``, ``plan``, ``survey``, ``refine``): it reads the kind's request from a
JSON file (or stdin) and prints its response.  Then one per module of
``service.commands`` (``export``, ``serve``, ``worker``), each exposing
``register(subparsers)``, which adds its subparser and sets ``handler`` (a function of
the parsed arguments returning the exit status).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence
from typing import Any

from service.commands.jsonio import add_input_argument, run_json_command
from service.registry import KINDS, Kind

COMMAND_MODULES = ("export", "serve", "worker")


def _register_kind(subparsers: Any, kind: Kind) -> None:
    parser = subparsers.add_parser(kind.cli, help=kind.cli_help)
    add_input_argument(parser)

    def handle(args: argparse.Namespace) -> int:
        return run_json_command(args, kind.request, kind.function())

    parser.set_defaults(handler=handle)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="auvplan", description="Motion planning for under-actuated underwater vehicles."
    )
    subparsers = parser.add_subparsers(dest="command", required=True)
    for kind in KINDS.values():
        if kind.cli is not None:
            _register_kind(subparsers, kind)
    for name in COMMAND_MODULES:
        importlib.import_module(f"service.commands.{name}").register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        status: int = args.handler(args)
    except BrokenPipeError:
        # the reader went away (``auvplan plan req.json | head``): not an error of ours;
        # point stdout at devnull so the interpreter's final flush does not raise again
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    return status


if __name__ == "__main__":
    sys.exit(main())
