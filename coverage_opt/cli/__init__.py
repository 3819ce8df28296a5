"""The ``coverage-opt`` command line (the project's conventions (docs/cli.rst)).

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

__all__ = ["main", "build_parser", "COMMAND_MODULES", "check_outputs"]

COMMAND_MODULES = [
    "coverage_opt.cli.core",
    "coverage_opt.cli.exact",
    "coverage_opt.cli.goal",
    "coverage_opt.cli.sweep",
    "coverage_opt.cli.train",
    "coverage_opt.cli.interpolate",
    "coverage_opt.cli.live",
    "coverage_opt.cli.interpolators",
    "coverage_opt.cli.view",
    "coverage_opt.cli.data",
]


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, as argparse does, but without the usage dump
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """The ``coverage-opt`` argument parser, with one sub-command per module.

    Every module of :data:`COMMAND_MODULES` adds its commands through its
    ``register(subparsers)``; each command stores its handler as ``func``.

    Returns
    -------
    argparse.ArgumentParser
        The parser; usage errors exit with status 2 after one line on stderr.
    """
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


#: Argument names that hold files a command reads; an output may be none of them.
INPUT_ARGS = ("instance", "scene", "poses", "points", "start", "goal", "policy", "runs",
              "init", "clouds", "bag", "files", "tool_track")
#: Argument names that hold files a command writes (plot's -o is a folder).
OUTPUT_ARGS = ("output", "log", "rerun", "scene_out")


def _text(exc: BaseException) -> str:
    """A one-line description of ``exc``, never empty."""
    msg = " ".join(str(exc).split())
    if isinstance(exc, MemoryError):
        return ("out of memory" + (f" ({msg})" if msg else "") +
                "; the input is too large for this machine (try fewer points or cameras)")
    if isinstance(exc, OSError) and not msg:
        return f"{type(exc).__name__} (operating system error)"
    if isinstance(exc, OSError) and exc.filename and str(exc.filename) not in msg:
        msg = f"{exc.filename}: {msg}"
    return msg or type(exc).__name__


def _cloud_frames(args) -> list[str]:
    """The frame files of ``--clouds`` (inputs too), except a scene file among them.

    A scene written into the folder of its clouds (``DIR/scene.npz``) is no frame of
    the next run; any other file of the sequence is.
    """
    clouds = getattr(args, "clouds", None)
    if clouds is None:
        return []
    import zipfile

    from problems.formats import sequence_files

    try:
        files = sequence_files(clouds)
    except CoverageOptError:
        return []  # reported, with its reason, when the command reads them
    out = []
    for f in files:
        try:
            with zipfile.ZipFile(f) as zf:
                if "header.npy" in zf.namelist() and "tool_tip.npy" in zf.namelist():
                    continue  # a scene file, not a cloud
        except (OSError, zipfile.BadZipFile, ValueError):
            pass
        out.append(str(f))
    return out


def check_outputs(args) -> None:
    """Refuse, before any work, an output that is a folder, a device, or one of the
    command's inputs (see :mod:`coverage_opt.files`).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line; its :data:`INPUT_ARGS` are the inputs and its
        :data:`OUTPUT_ARGS` the outputs checked (``plot``'s ``-o`` is a folder, only
        refused when it is one of the inputs).

    Raises
    ------
    InvalidFileError
        When an output cannot be written or is also an input.
    """
    from coverage_opt.files import check_output

    given: list[object] = []
    for name in INPUT_ARGS:
        v = getattr(args, name, None)
        if v is None:
            continue
        given.extend(v if isinstance(v, (list, tuple)) else [v])
    inputs = [str(v) for v in given if isinstance(v, (str, os.PathLike))]
    inputs += _cloud_frames(args)
    for name in OUTPUT_ARGS:
        out = getattr(args, name, None)
        if not isinstance(out, (str, os.PathLike)):
            continue
        if args.command == "plot" and name == "output":
            from coverage_opt.files import _same_file

            for src in inputs:
                if _same_file(src, out):
                    from coverage_opt.errors import InvalidFileError

                    raise InvalidFileError(out, "is also an input of this command")
            continue
        check_output(out, inputs)


def main(argv=None) -> int:
    """Entry point of ``coverage-opt``; returns the exit status.

    0 success, 1 an error the input or the environment caused (one line on stderr
    naming the file, flag or variable), 2 a usage error, 3 an internal fault (a bug),
    130 interrupted (SIGINT), 143 terminated (SIGTERM; 129 SIGHUP). The environment
    variables are checked first (:func:`coverage_opt.environment.check_environment`);
    the signals are turned into exceptions for the whole run
    (:func:`coverage_opt.interrupts.signal_handlers`), so an interrupted command
    leaves its earlier output as it was and no temporary file behind.

    Parameters
    ----------
    argv : list of str, optional
        The arguments after the program name (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit status.
    """
    from coverage_opt.environment import check_environment
    from coverage_opt.interrupts import (
        deferred_signals,
        exit_status,
        received,
        signal_handlers,
        signal_name,
    )

    def interrupted(exc: KeyboardInterrupt) -> int:
        """Say what signal ended the command (one line) and return its exit status.

        Parameters
        ----------
        exc : KeyboardInterrupt
            The signal's exception (:class:`~coverage_opt.interrupts.Terminated` for
            SIGTERM and SIGHUP).

        Returns
        -------
        int
            ``128 + signal``.
        """
        with deferred_signals():
            print(f"coverage-opt: {signal_name(exc)}", file=sys.stderr)
            sys.stderr.flush()
        return exit_status(exc)

    with signal_handlers():
        try:
            parser = build_parser()
            args = parser.parse_args(argv)
            check_environment()
            check_outputs(args)
            rc = args.func(args)
        except KeyboardInterrupt as exc:  # SIGINT, and SIGTERM / SIGHUP (Terminated)
            return interrupted(exc)
        except BaseException as exc:
            # a signal that landed inside a library's cleanup can come out as another
            # error (a ZIP file that cannot close, a reader's TypeError): the signal
            # ended the command, and is what it reports
            sig = received()
            if sig is not None and not isinstance(exc, SystemExit):
                return interrupted(sig)
            return _failure(exc)
    return int(rc or 0)


def _failure(exc: BaseException) -> int:
    """The message and exit status of a command that ``exc`` ended (no signal came).

    Parameters
    ----------
    exc : BaseException
        What ended the command; one that is no :class:`Exception` (``SystemExit``
        of a usage error) is raised again.

    Returns
    -------
    int
        1 for an error of the input or the environment, 3 for an internal fault.
    """
    from coverage_opt.environment import env_flag

    if isinstance(exc, (CoverageOptError, MemoryError, OSError)):
        print(f"coverage-opt: error: {_text(exc)}", file=sys.stderr)
        return 1
    if not isinstance(exc, Exception):
        raise exc
    # the last line of defence: never a traceback
    try:
        debug = env_flag("COVERAGE_OPT_DEBUG")
    except CoverageOptError:
        debug = False
    if debug:
        raise exc
    print(f"coverage-opt: internal error: {type(exc).__name__}: {_text(exc)} "
          "(set COVERAGE_OPT_DEBUG=1 for a traceback)", file=sys.stderr)
    return 3


def entry() -> None:
    """The ``coverage-opt`` console script: :func:`main` on ``sys.argv``, then exit."""
    sys.exit(main())
