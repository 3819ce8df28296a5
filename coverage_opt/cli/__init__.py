"""The ``coverage-opt`` command line (SPEC section 9).

Each command lives in a module of this package that defines ``register(subparsers)``;
:data:`COMMAND_MODULES` lists them in the order ``--help`` shows. Every error the
library raises on purpose becomes one line on stderr and exit status 1; usage errors
exit with 2 (argparse); nothing prints a traceback unless ``COVERAGE_OPT_DEBUG=1``.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from coverage_opt.errors import CoverageOptError

__all__ = ["main", "build_parser", "COMMAND_MODULES"]

COMMAND_MODULES = [
    "coverage_opt.cli.core",
    "coverage_opt.cli.exact",
    "coverage_opt.cli.goal",
    "coverage_opt.cli.sweep",
    "coverage_opt.cli.train",
    "coverage_opt.cli.interpolate",
    "coverage_opt.cli.data",
]


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, as argparse does, but without the usage dump
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="coverage-opt",
                     description="Multicamera viewpoint planning: coverage, goal poses, "
                                 "interpolation.")
    from coverage_opt import __version__

    parser.add_argument("--version", action="version", version=f"coverage-opt {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for mod in COMMAND_MODULES:
        importlib.import_module(mod).register(sub)
    return parser


def main(argv=None) -> int:
    """Entry point of ``coverage-opt``; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        rc = args.func(args)
    except CoverageOptError as exc:
        print(f"coverage-opt: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("coverage-opt: interrupted", file=sys.stderr)
        return 130
    except (MemoryError, OSError) as exc:
        print(f"coverage-opt: error: {exc}", file=sys.stderr)
        return 1
    except Exception as exc:  # noqa: BLE001 - last line of defence: never a traceback
        if os.environ.get("COVERAGE_OPT_DEBUG"):
            raise
        print(f"coverage-opt: internal error: {type(exc).__name__}: {exc} "
              "(set COVERAGE_OPT_DEBUG=1 for a traceback)", file=sys.stderr)
        return 3
    return int(rc or 0)


def entry() -> None:  # console script
    sys.exit(main())
