"""The ``ccc`` command: one sub-command per module of this package (run, design, bag, ...)."""
from __future__ import annotations

import argparse
import importlib
import sys

# Each module named here defines ``add_parser(subparsers)`` which adds its sub-command(s) and sets
# ``func`` (called with the parsed args, returns the exit code).
COMMAND_MODULES = ["run", "bag"] + (["design"] if (__import__("pathlib").Path(__file__).parent / "design.py").exists() else [])


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every sub-command."""
    parser = argparse.ArgumentParser(prog="ccc", description="Connected Cruise Control for heavy-duty trucks")
    sub = parser.add_subparsers(dest="command", required=True)
    for name in COMMAND_MODULES:
        importlib.import_module(f"ccc_ros.cli.{name}").add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``ccc`` console script."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
