"""Interpolator registry over the entry-point group ``coverage_opt.interpolators``.

Built-in interpolators (``st``, ``sd``, ``sv``, ``rh``, ``graph``) are registered
through the same entry points as plugins such as ``rl``, so the plugin path is
always exercised. Listing names imports nothing.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from coverage_opt.errors import (
    CoverageOptError,
    InvalidParameterError,
    SolverUnavailableError,
)

if TYPE_CHECKING:
    from importlib.metadata import EntryPoint

    from coverage_opt.interpolation.base import Interpolator

__all__ = ["GROUP", "interpolator_names", "get_interpolator_class", "make_interpolator",
           "interpolator_info", "describe"]

GROUP = "coverage_opt.interpolators"


def _group() -> dict[str, EntryPoint]:
    from solvers.registry import load_group

    return load_group(GROUP)


def interpolator_names() -> list[str]:
    """Names of all registered interpolators, sorted.

    Returns
    -------
    list of str

    Examples
    --------
    >>> {"st", "sd", "sv"} <= set(interpolator_names())
    True
    """
    return sorted(_group())


def get_interpolator_class(name: str) -> type[Interpolator]:
    """The interpolator class registered as ``name``.

    Parameters
    ----------
    name : str
        A registered name (``st``, ``sd``, ``sv``, ``rh``, ``graph``, or a plugin's).

    Returns
    -------
    type
        The :class:`~coverage_opt.interpolation.base.Interpolator` subclass.

    Raises
    ------
    UnknownNameError
        No interpolator has that name.
    SolverUnavailableError
        Its module cannot be imported (a missing optional dependency).

    Examples
    --------
    >>> get_interpolator_class("st").__name__
    'StraightTurns'
    """
    from solvers.registry import load_class

    cls: type[Interpolator] = load_class(GROUP, name, "interpolation method", "methods")
    return cls


def make_interpolator(name: str, **options: Any) -> Interpolator:
    """Instantiate the interpolator ``name`` with keyword options.

    Parameters
    ----------
    name : str
        A registered name (:func:`interpolator_names`).
    **options
        Keyword arguments of the interpolator's constructor.

    Returns
    -------
    Interpolator

    Raises
    ------
    UnknownNameError
        No interpolator has that name.
    SolverUnavailableError
        It is unavailable here (:meth:`~coverage_opt.interpolation.base.Interpolator.available`).
    InvalidParameterError
        Its constructor does not accept ``options``.

    Examples
    --------
    >>> make_interpolator("st").name
    'st'
    """
    cls = get_interpolator_class(name)
    ok, why = cls.available()
    if not ok:
        raise SolverUnavailableError(f"interpolation method {name!r} is unavailable: {why}")
    try:
        return cls(**options)
    except TypeError as exc:
        raise InvalidParameterError(f"interpolation method {name!r} does not accept these "
                                    f"options: {exc}") from None


def interpolator_info() -> list[dict[str, Any]]:
    """One row per registered interpolator: name, available and why not, whether it is
    causal, description.

    Returns
    -------
    list of dict
        Keys ``name``, ``available``, ``why``, ``causal`` (it reads no future frame:
        :attr:`~coverage_opt.interpolation.base.Interpolator.causal`; None when its
        class cannot be loaded) and ``description``, sorted by name.

    Examples
    --------
    >>> row = next(r for r in interpolator_info() if r["name"] == "st")
    >>> row["available"], bool(row["description"])
    (True, True)
    """
    rows = []
    for name in interpolator_names():
        description = ""
        causal = None
        try:
            cls = get_interpolator_class(name)
            description = describe(cls)
            causal = bool(getattr(cls, "causal", True))
            ok, why = cls.available()
        except CoverageOptError as exc:
            ok, why = False, str(exc)
        rows.append({"name": name, "available": bool(ok), "why": why, "causal": causal,
                     "description": description})
    return rows


def describe(cls: type) -> str:
    """An interpolator's one-line description: its ``description`` attribute, else the
    first line of its docstring.

    Parameters
    ----------
    cls : type
        The interpolator class (any class with a ``description`` or a docstring).

    Returns
    -------
    str
        The description, or ``""`` when there is none.

    Examples
    --------
    >>> class Mine:
    ...     "Walks straight to the goal."
    >>> describe(Mine)
    'Walks straight to the goal.'
    """
    text = getattr(cls, "description", "") or ""
    if not text:
        doc = (cls.__doc__ or "").strip()
        text = doc.splitlines()[0].strip() if doc else ""
    return text
