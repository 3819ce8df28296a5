"""The error hierarchy of coverage-opt.

Every error the library raises on purpose derives from :class:`CoverageOptError`; the
command line turns each into a one-line message and a non-zero exit.
"""

from __future__ import annotations

import os

__all__ = [
    "CoverageOptError",
    "InvalidInstanceError",
    "InvalidParameterError",
    "InvalidFileError",
    "InfeasibleError",
    "SolverUnavailableError",
    "UnknownNameError",
    "ProblemTooLargeError",
    "UnsupportedInstanceError",
    "FutureFrameError",
    "InvalidEnvironmentError",
]


class CoverageOptError(Exception):
    """Base class of every error raised on purpose by coverage-opt."""


class InvalidInstanceError(CoverageOptError, ValueError):
    """An instance (arrays, budget, semantics) breaks the model of the project's conventions (docs/conventions.rst, The coverage problem)."""


class InvalidParameterError(CoverageOptError, ValueError):
    """A function or solver parameter has a wrong type or value."""


class InvalidFileError(CoverageOptError, ValueError):
    """A file is missing, malformed, truncated, of an unknown schema, or inconsistent.

    The message names the file.

    Parameters
    ----------
    path : str or os.PathLike
        The file; kept as ``self.path`` (a string) and put first in the message.
    problem : str
        What is wrong with it; kept as ``self.problem``.
    """

    def __init__(self, path: str | os.PathLike[str], problem: str) -> None:
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


class InfeasibleError(CoverageOptError, ValueError):
    """No selection keeps the motion budget."""


class SolverUnavailableError(CoverageOptError, ImportError):
    """A solver or interpolator exists but its back-end cannot be imported here."""


class UnknownNameError(CoverageOptError, KeyError):
    """A solver, interpolator or scene name that is not registered."""

    def __str__(self) -> str:  # KeyError quotes its message; keep it plain
        return str(self.args[0]) if self.args else ""


class ProblemTooLargeError(CoverageOptError, ValueError):
    """The instance exceeds a solver's documented size limit."""


class UnsupportedInstanceError(CoverageOptError, ValueError):
    """The instance uses a feature (pairwise conflicts, say) that the solver does not handle."""


class FutureFrameError(CoverageOptError, LookupError):
    """A live planner's interpolator read a frame that has not arrived yet (or one no
    longer kept): it is not causal (:attr:`coverage_opt.interpolation.base.Interpolator.causal`)."""


class InvalidEnvironmentError(CoverageOptError, ValueError):
    """An environment variable of coverage-opt holds a value that does not parse.

    The message names the variable.

    Parameters
    ----------
    name : str
        The variable; kept as ``self.name``.
    problem : str
        What is wrong with its value; kept as ``self.problem``.
    """

    def __init__(self, name: str, problem: str) -> None:
        self.name = name
        self.problem = problem
        super().__init__(f"environment variable {name}: {problem}")
