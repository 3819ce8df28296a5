"""Solution files: ``coverage-opt/solution@1``."""

from __future__ import annotations

from coverage_opt.errors import CoverageOptError, InvalidFileError
from coverage_opt.io.strict_json import _field, _number_or_null, _short, read_json, write_json
from coverage_opt.model import Solution, SolveStatus

__all__ = ["SOLUTION_SCHEMA", "solution_to_dict", "solution_from_dict", "save_solution",
           "load_solution"]

SOLUTION_SCHEMA = "coverage-opt/solution@1"


def solution_to_dict(solution: Solution) -> dict:
    return {"schema": SOLUTION_SCHEMA, **solution.to_dict()}


def solution_from_dict(data: dict, path="<solution>") -> Solution:
    """Parse a solution object strictly (types of every field checked)."""
    for key in ("solver", "status", "selection", "objective", "bound", "motion_cost",
                "wall_time_s"):
        _field(data, key, path)
    if not isinstance(data["solver"], str):
        raise InvalidFileError(path, f"field 'solver' must be a string, got "
                                     f"{_short(data['solver'])}")
    try:
        status = SolveStatus(data["status"])
    except (ValueError, TypeError):
        raise InvalidFileError(path, f"unknown status {_short(data['status'])}") from None
    sel = data["selection"]
    if sel is not None:
        if not isinstance(sel, list) or any(isinstance(x, bool) or not isinstance(x, int)
                                            or x < 0 for x in sel):
            raise InvalidFileError(path, "field 'selection' must be a list of integers "
                                         ">= 0 or null")
    objective = _number_or_null(data, "objective", path)
    bound = _number_or_null(data, "bound", path)
    motion = _number_or_null(data, "motion_cost", path)
    wall = _number_or_null(data, "wall_time_s", path)
    if wall is None or wall < 0:
        raise InvalidFileError(path, "field 'wall_time_s' must be a number >= 0")
    stats = data.get("stats", {})
    if not isinstance(stats, dict):
        raise InvalidFileError(path, "field 'stats' must be an object")
    try:
        return Solution(data["solver"], status, sel, objective, bound, motion, wall, stats)
    except CoverageOptError as exc:
        raise InvalidFileError(path, str(exc)) from None


def save_solution(solution: Solution, path) -> None:
    write_json(path, solution_to_dict(solution))


def load_solution(path) -> Solution:
    return solution_from_dict(read_json(path, SOLUTION_SCHEMA), path)
