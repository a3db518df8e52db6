"""The ``ccc`` command: one sub-command per module of this package (run, design, bag, ...)."""
from __future__ import annotations

import argparse
import importlib
import sys

# Each module named here defines ``add_parser(subparsers)`` which adds its sub-command(s) and sets
# ``func`` (called with the parsed args, returns the exit code). The studies live in the ccc_studies package
# (which depends on this one and on sim_node), so they are loaded only when it is installed.
COMMAND_MODULES = ["ccc_ros.cli.run", "ccc_ros.cli.bag", "ccc_ros.cli.design", "ccc_ros.cli.replay"]
OPTIONAL_MODULES = ["ccc_studies.degraded_v2v", "ccc_studies.virtual_truck_cli", "ccc_studies.penetration",
                    "ccc_studies.reproduce_cli"]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every sub-command."""
    parser = argparse.ArgumentParser(prog="ccc", description="Connected Cruise Control for heavy-duty trucks")
    from ..paths import version
    parser.add_argument("--version", action="version", version=f"%(prog)s {version()}")
    sub = parser.add_subparsers(dest="command", required=True)
    for name in COMMAND_MODULES:
        importlib.import_module(name).add_parser(sub)
    for name in OPTIONAL_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError:
            continue
        module.add_parser(sub)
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
