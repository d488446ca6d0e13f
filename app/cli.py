"""The `reposelab` command line: `reposelab <command> --help` lists each command's options.

With no command it starts the GUI on 127.0.0.1 with the embedded default material (Longgu 31).
"""
from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from app import commands


def _command_modules():
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        yield importlib.import_module(f"{commands.__name__}.{info.name}")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="reposelab",
        description="DEM calibration lab for agricultural bulk materials. "
        "Without a command, starts the browser GUI (same as `reposelab gui`).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in _command_modules():
        p = sub.add_parser(module.NAME, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser()
    if not argv:
        argv = ["gui"]
    args = parser.parse_args(argv)
    if not hasattr(args, "_run"):
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except ValueError as err:  # bad input: a message the user can act on, no traceback
        notes = "".join(f"\n  {n}" for n in getattr(err, "__notes__", ()))  # e.g. which runs a stage kept
        print(f"reposelab {args.command}: error: {err}{notes}", file=sys.stderr)
        return 2
    except OSError as err:  # a file that cannot be read or written: name it
        where = f" {err.filename}" if err.filename else ""
        print(f"reposelab {args.command}: error: cannot use{where}: {err.strerror or err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
