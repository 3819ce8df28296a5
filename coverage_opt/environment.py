"""The environment variables of coverage-opt, each parsed strictly in one place.

Every ``COVERAGE_OPT_*`` variable the library reads goes through this module. A
value that is set but does not parse (``inf``, ``nan``, a negative or a too large
number, a word where a number is expected) is refused with an
:class:`~coverage_opt.errors.InvalidEnvironmentError` whose one line names the
variable; it is never ignored, and never reaches an arithmetic error. An empty value
counts as not set. The command line checks them all (:func:`check_environment`)
before any work.

================================  ================================================================
``COVERAGE_OPT_MAX_READ_MB``      read limit of one file, MiB (a number > 0; default 2048)
``COVERAGE_OPT_MEMORY_MB``        memory the instance builders may plan with, MiB (> 0)
``COVERAGE_OPT_CONNECT_TIMEOUT``  seconds to wait for a dask scheduler (> 0; default 10)
``COVERAGE_OPT_DEBUG``            ``1``/``true``/``yes``/``on`` or ``0``/``false``/``no``/``off``:
                                  tracebacks of internal errors
``COVERAGE_OPT_CACHE``            folder of the RL scenario cache (not a file)
================================  ================================================================
"""

from __future__ import annotations

import math
import os
import re
from pathlib import Path

from coverage_opt.errors import InvalidEnvironmentError

__all__ = ["env_number", "env_flag", "env_folder", "check_environment", "VARIABLES",
           "MAX_MIB"]

#: The variables :func:`check_environment` checks, with what each must hold.
VARIABLES = {
    "COVERAGE_OPT_MAX_READ_MB": "a number of MiB > 0",
    "COVERAGE_OPT_MEMORY_MB": "a number of MiB > 0",
    "COVERAGE_OPT_CONNECT_TIMEOUT": "a number of seconds > 0",
    "COVERAGE_OPT_DEBUG": "0 or 1 (or true/false, yes/no, on/off)",
    "COVERAGE_OPT_CACHE": "a folder",
}
#: Largest MiB count a size variable takes: 2**63 bytes, what a file offset holds.
MAX_MIB = float(1 << 43)
#: Largest number of seconds a timeout variable takes (about eleven days).
MAX_SECONDS = 1e6
_PLAIN_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_TRUE = ("1", "true", "yes", "on")
_FALSE = ("0", "false", "no", "off")


def _value(name: str) -> str | None:
    text = os.environ.get(name)
    if text is None or not text.strip():
        return None
    return text.strip()


def env_number(name: str, *, maximum: float, what: str | None = None) -> float | None:
    """The number an environment variable holds, or None when it is not set (or empty).

    Parameters
    ----------
    name : str
        The variable (``"COVERAGE_OPT_MAX_READ_MB"``).
    maximum : float
        The largest value accepted.
    what : str, optional
        What it must hold, for the message (default :data:`VARIABLES`'s text).

    Returns
    -------
    float or None
        A finite number in ``(0, maximum]``, or None.

    Raises
    ------
    InvalidEnvironmentError
        For text that is not a plain decimal number (``inf``, ``nan``, ``0x10``,
        ``1_000``, a word), or a number <= 0 or above ``maximum``.

    Examples
    --------
    >>> os.environ["COVERAGE_OPT_X"] = "1.5"
    >>> env_number("COVERAGE_OPT_X", maximum=10)
    1.5
    >>> os.environ["COVERAGE_OPT_X"] = "inf"
    >>> env_number("COVERAGE_OPT_X", maximum=10, what="a number > 0")
    Traceback (most recent call last):
    ...
    coverage_opt.errors.InvalidEnvironmentError: environment variable COVERAGE_OPT_X: must be a number > 0, got 'inf'
    >>> del os.environ["COVERAGE_OPT_X"]
    """
    text = _value(name)
    if text is None:
        return None
    what = what or VARIABLES.get(name, "a number > 0")
    if not _PLAIN_NUMBER.fullmatch(text):
        raise InvalidEnvironmentError(name, f"must be {what}, got {text!r}")
    v = float(text)
    if not math.isfinite(v) or v <= 0:
        raise InvalidEnvironmentError(name, f"must be {what}, got {text!r}")
    if v > maximum:
        raise InvalidEnvironmentError(name, f"must be {what} and at most {maximum:g}, got "
                                            f"{text!r}")
    return v


def env_flag(name: str) -> bool:
    """Whether a yes/no environment variable is on (not set or empty: off).

    Parameters
    ----------
    name : str
        The variable (``"COVERAGE_OPT_DEBUG"``).

    Returns
    -------
    bool
        True for ``1``, ``true``, ``yes``, ``on``; False for ``0``, ``false``, ``no``,
        ``off`` or nothing (case-insensitive).

    Raises
    ------
    InvalidEnvironmentError
        For any other text.
    """
    text = _value(name)
    if text is None or text.lower() in _FALSE:
        return False
    if text.lower() in _TRUE:
        return True
    raise InvalidEnvironmentError(name, f"must be {VARIABLES.get(name, '0 or 1')}, "
                                        f"got {text!r}")


def env_folder(name: str) -> Path | None:
    """The folder an environment variable names, or None when it is not set.

    Parameters
    ----------
    name : str
        The variable (``"COVERAGE_OPT_CACHE"``).

    Returns
    -------
    Path or None
        The folder (it need not exist yet).

    Raises
    ------
    InvalidEnvironmentError
        When it names something that exists and is not a folder, or holds a NUL.
    """
    text = os.environ.get(name)
    if text is None or not text:
        return None
    if "\x00" in text:
        raise InvalidEnvironmentError(name, "must be a folder, got a name with a NUL byte")
    p = Path(text)
    if p.exists() and not p.is_dir():
        raise InvalidEnvironmentError(name, f"must be a folder, got {text!r}, which is a "
                                            "file")
    return p


def check_environment() -> None:
    """Check every variable of :data:`VARIABLES` (the command line's first step).

    Raises
    ------
    InvalidEnvironmentError
        For the first variable whose value does not parse, naming it.
    """
    env_number("COVERAGE_OPT_MAX_READ_MB", maximum=MAX_MIB)
    env_number("COVERAGE_OPT_MEMORY_MB", maximum=MAX_MIB)
    env_number("COVERAGE_OPT_CONNECT_TIMEOUT", maximum=MAX_SECONDS)
    env_flag("COVERAGE_OPT_DEBUG")
    env_folder("COVERAGE_OPT_CACHE")
