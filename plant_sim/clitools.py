"""Shared wiring for the console scripts (`gcs`, `plant-sim`).

Each subcommand lives in its own module exposing ``add_arguments(parser)`` and
``run(args) -> int``. Errors map to the project's exit codes: 0 success, 2 bad input
(config/arguments; the message names the file, the key and the reason), 1 runtime failure.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from plant_sim.configfile import ConfigError


def run_cli(prog: str, description: str, subcommands: dict[str, tuple[str, str]],
            argv: list[str] | None = None) -> int:
    """Parse ``argv`` and run the chosen subcommand; returns the process exit code."""
    parser = argparse.ArgumentParser(prog=prog, description=description)
    sub = parser.add_subparsers(dest="command", required=True)
    chosen = (argv if argv is not None else sys.argv[1:])[:1]
    for name, (module_name, help_text) in subcommands.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if chosen == [name]:  # import only the module that runs (keeps start-up fast)
            module = importlib.import_module(module_name)
            module.add_arguments(p)
            p.set_defaults(_module=module)
    args = parser.parse_args(argv)  # argparse itself exits with 2 on bad arguments
    try:
        return int(args._module.run(args) or 0)
    except ConfigError as exc:
        print(f"{prog}: config error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
