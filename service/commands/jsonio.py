"""Shared plumbing of the JSON subcommands: read a request, run it, print the answer.

A request comes from a file path or standard input.  Schema errors and domain
errors go to standard error as JSON naming the field, with exit status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from service.errors import dotted_path
from service.usecases.convert import DomainError

Request = TypeVar("Request", bound=BaseModel)

EXIT_OK = 0
EXIT_BAD_REQUEST = 2


def add_input_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "request", nargs="?", default="-", help="JSON request file ('-' or omitted: stdin)"
    )
    parser.add_argument("--indent", type=int, default=2, help="indentation of the JSON output")


def _fail(errors: list[dict[str, Any]]) -> int:
    json.dump({"errors": errors}, sys.stderr, indent=2)
    sys.stderr.write("\n")
    return EXIT_BAD_REQUEST


def run_json_command(
    args: argparse.Namespace,
    schema: type[Request],
    serve: Callable[[Request], BaseModel],
) -> int:
    """Parse ``args.request`` with ``schema``, call ``serve`` and print its response."""
    try:
        if args.request == "-":
            text = sys.stdin.read()
        else:
            with open(args.request, encoding="utf-8") as handle:
                text = handle.read()
    except OSError as exc:
        return _fail([{"field": "request", "reason": f"cannot read: {exc.strerror}"}])
    try:
        request = schema.model_validate_json(text)
    except ValidationError as exc:
        return _fail(
            [
                {"field": dotted_path(e["loc"]) or "request", "reason": e["msg"]}
                for e in exc.errors()
            ]
        )
    try:
        response = serve(request)
    except DomainError as exc:
        return _fail([{"field": exc.field, "reason": exc.reason}])
    sys.stdout.write(response.model_dump_json(indent=args.indent or None))
    sys.stdout.write("\n")
    return EXIT_OK
