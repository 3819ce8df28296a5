"""JSON Schema files of every file format coverage-opt writes.

Each format ``coverage-opt/NAME@1`` has a file ``NAME.schema.json`` (JSON Schema,
draft 2020-12) beside this module, so other tools can validate the files without
importing coverage-opt. Schemas pin the required fields and their types; they allow
additional fields, which readers ignore. The documentation's file-format pages
describe each field.

Examples
--------
>>> from coverage_opt.schemas import load_schema, schema_names
>>> "instance" in schema_names()
True
>>> load_schema("coverage-opt/solution@1")["required"][:3]
['schema', 'solver', 'status']
"""

from __future__ import annotations

import json
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

__all__ = ["schema_names", "schema_path", "load_schema"]

_SUFFIX = ".schema.json"


def schema_names() -> list[str]:
    """Names of the shipped schemas (``instance``, ``solution``, ...), sorted.

    Returns
    -------
    list of str
        The short name of each ``NAME.schema.json`` beside this module.

    Examples
    --------
    >>> schema_names()[:3]
    ['camera', 'compare', 'goal-poses']
    """
    root = resources.files(__name__)
    return sorted(p.name[: -len(_SUFFIX)] for p in root.iterdir() if p.name.endswith(_SUFFIX))


def _name(name: str) -> str:
    # "coverage-opt/instance@1" -> "instance"
    if name.startswith("coverage-opt/"):
        name = name.split("/", 1)[1]
    return name.split("@", 1)[0]


def schema_path(name: str) -> Path:
    """Path of the schema file of ``name`` (``"instance"`` or ``"coverage-opt/instance@1"``).

    Parameters
    ----------
    name : str
        A short name or a schema id (``"coverage-opt/NAME@VERSION"``; the version is
        not checked).

    Returns
    -------
    Path
        The ``NAME.schema.json`` file.

    Raises
    ------
    KeyError
        When no schema of that name is shipped.

    Examples
    --------
    >>> schema_path("run").name
    'run.schema.json'
    """
    short = _name(name)
    if short not in schema_names():
        raise KeyError(f"no schema {name!r}; known: {', '.join(schema_names())}")
    return Path(str(resources.files(__name__).joinpath(short + _SUFFIX)))


@cache
def _load(short: str) -> str:
    return schema_path(short).read_text()


def load_schema(name: str) -> dict[str, Any]:
    """The schema of ``name`` as a dict (a fresh copy each call).

    Parameters
    ----------
    name : str
        A short name or a schema id, as for :func:`schema_path`.

    Returns
    -------
    dict
        The parsed JSON Schema.

    Examples
    --------
    >>> load_schema("instance")["properties"]["semantics"]
    {'enum': ['binary', 'soft']}
    """
    schema: dict[str, Any] = json.loads(_load(_name(name)))
    return schema
