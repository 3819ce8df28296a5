"""Write the coverage MILP as ``.mps`` or ``.lp`` for any outside solver (via highspy).

The model is the strengthened one of :mod:`solvers.milp_highs` after the shared
presolve, stated as a maximisation with the constant of always-covered points as the
objective offset, so its optimum equals the instance's. Columns ``C_i_k`` are the
candidate binaries with the original camera and candidate indices; ``v_j`` are the
(merged) points that remain.
"""

from __future__ import annotations

import os
from pathlib import Path

from coverage_opt.errors import InvalidFileError, InvalidParameterError
from coverage_opt.files import atomic_path
from coverage_opt.model import Instance

__all__ = ["export_model", "FORMATS"]

FORMATS = (".mps", ".lp")


def export_model(instance: Instance, path, *, strengthen: bool = True) -> Path:
    """Write the MILP of ``instance`` to ``path`` (format from the suffix).

    Parameters
    ----------
    instance : Instance
    path : str or Path
        Ending in ``.mps`` or ``.lp``.
    strengthen : bool
        Include the hull inequalities (False: the plain model of SPEC section 5).

    Returns
    -------
    Path

    Examples
    --------
    >>> import tempfile, os
    >>> from solvers.testing import random_instance
    >>> out = export_model(random_instance(3, 3, 10, seed=0),
    ...                    os.path.join(tempfile.mkdtemp(), "m.mps"))
    >>> out.suffix
    '.mps'
    """
    from solvers.milp_highs import build_milp, highs_model

    if not isinstance(instance, Instance):
        raise InvalidParameterError(
            f"export_model() needs an Instance, got {type(instance).__name__}")
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise InvalidFileError(path, f"unknown model format {path.suffix!r}; use .mps or .lp")
    instance.check_feasible()
    h = highs_model(build_milp(instance, strengthen=strengthen), maximize=True)
    # HiGHS picks the format from the suffix, so the temporary file keeps it
    with atomic_path(path, suffix=suffix) as tmp:
        status = h.writeModel(tmp)
        if "Error" in str(status) or os.path.getsize(tmp) == 0:
            raise InvalidFileError(path, "HiGHS could not write the model")
    return path
