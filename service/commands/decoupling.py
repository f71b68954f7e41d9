"""``auvplan decoupling``: the decoupling analysis of a vehicle and actuator set."""

from __future__ import annotations

import argparse
from typing import Any

from service.adapter import run_decoupling
from service.commands.jsonio import add_input_argument, run_json_command
from service.schemas.decoupling import DecouplingRequest


def _handle(args: argparse.Namespace) -> int:
    return run_json_command(args, DecouplingRequest, run_decoupling)


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "decoupling",
        help="decoupling vector fields, candidate checks and kinematic controllability",
    )
    add_input_argument(parser)
    parser.set_defaults(handler=_handle)
