"""coverage-opt: where a set of cameras inside a patient's abdomen should look next.

The common names are available from the top level, and every subpackage is an
attribute; both load lazily on first use (so that ``import coverage_opt`` stays light
and the layers import in order)::

    import coverage_opt
    scene = coverage_opt.make_scene()
    inst = coverage_opt.build_instance(scene, 0, coverage_opt.initial_poses())
    sol = coverage_opt.solve(inst, "bnb")                            # a name or a Solver
    table = coverage_opt.compare_solvers(inst, "bnb,greedy,lp-relax")  # objective, bound, gap
    goal = coverage_opt.find_goal_poses(scene, 561)
    goal.save("goal.json")                                           # as `coverage-opt goal`
    run = coverage_opt.interpolate(scene, "st", goal=goal)           # as `coverage-opt interpolate`

The three uses, and where each name lives:

- solve and compare: :func:`solve`, :func:`compare_solvers` (a :class:`Comparison`),
  :func:`make_solver`, :func:`solver_names`, :func:`evaluate`,
  :func:`compare_selections` (the paper's B between two selections);
- goal poses and interpolation: :func:`find_goal_poses` (a :class:`GoalResult` with
  ``save``), :func:`load_goal`, :func:`interpolate` (a :class:`Run` with ``save``),
  :func:`load_run`, :func:`make_interpolator`, :func:`interpolator_names`;
- live planning: :class:`LivePlanner` (one command a frame, under a deadline),
  :class:`LiveFrame`, :func:`live_replay` (``coverage-opt live``), :func:`load_live_run`;
- scenes, instances and files: :func:`make_scene`, :func:`load_scene`,
  :func:`save_scene`, :func:`load_cloud`, :func:`scene_from_clouds`,
  :func:`scene_from_depth` (depth or RGB-D frames with :func:`read_intrinsics`, an
  :class:`Intrinsics`),
  :func:`cloud_scene`, :func:`initial_poses`, :func:`table1_goal_poses` (the paper's
  Table 1 goal, not a computed one), :func:`build_instance`, :class:`InstanceConfig`,
  :func:`load_instance`, :func:`save_instance`, :func:`load_solution`,
  :func:`save_solution`, :func:`load_poses`, :func:`save_poses`;
- cameras and exports: :class:`CameraModel` (the paper's cone, the default),
  :class:`PinholeCamera` (an image: fx, fy, cx, cy, width, height), :func:`load_camera`
  (a camera file, a goal's camera or a recording's intrinsics, as ``--camera`` reads),
  :func:`save_camera`, :func:`export_poses` (nerfstudio, ROS, Open3D).
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

#: Top-level name -> (module, name there).
_LAZY: dict[str, tuple[str, str]] = {
    name: (module, name) for module, names in {
        "coverage_opt.model": ["Instance", "Solution", "SolveStatus", "evaluate",
                               "compare_selections"],
        "coverage_opt.errors": ["CoverageOptError"],
        "coverage_opt.io": ["save_camera", "load_instance", "save_instance", "load_solution",
                            "save_solution", "load_poses", "save_poses"],
        "coverage_opt.api": ["solve"],
        "solvers.compare": ["compare_solvers", "Comparison"],
        "solvers.registry": ["make_solver", "solver_names"],
        "problems.scenes": ["Scene", "make_scene", "load_scene", "save_scene"],
        "problems.table1": ["initial_poses"],
        "problems.instances": ["build_instance", "InstanceConfig"],
        "problems.formats": ["load_cloud"],
        "problems.sequences": ["scene_from_clouds"],
        "problems.depth": ["scene_from_depth", "read_intrinsics", "Intrinsics"],
        "problems.clouds": ["cloud_scene"],
        "coverage_opt.goal": ["find_goal_poses", "load_goal", "GoalResult"],
        "coverage_opt.interpolation": ["interpolate", "load_run", "Run", "make_interpolator",
                                       "interpolator_names"],
        "coverage_opt.live": ["LivePlanner", "LiveFrame", "load_live_run"],
        "coverage_opt.geometry": ["CameraModel", "PinholeCamera"],
        "coverage_opt.io.export_poses": ["export_poses"],
    }.items() for name in names
}
_LAZY["table1_goal_poses"] = ("problems.table1", "goal_poses")
_LAZY["live_replay"] = ("coverage_opt.live", "replay")
_LAZY["load_camera"] = ("problems.cameras", "load_camera_file")

#: The subpackages and modules reachable as attributes (``coverage_opt.goal``, ...).
_SUBMODULES = ("api", "cli", "errors", "files", "geometry", "goal", "interpolation", "io",
               "limits", "live", "model", "plotting", "rl", "schemas", "scoring", "sweep",
               "tolerance", "validation", "viewer")

__all__ = ["__version__", *_LAZY]


def __getattr__(name: str) -> Any:
    """Import a top-level name from its module on first use and keep it here.

    Parameters
    ----------
    name : str
        The attribute asked for: one of :data:`__all__` less ``__version__``, or a
        subpackage (``goal``, ``sweep``, ``model``, ...).

    Returns
    -------
    object
        The function or class ``name`` of the module it lives in, or the subpackage.

    Raises
    ------
    AttributeError
        When ``name`` is not one of the lazily loaded names.
    """
    if name in _LAZY:
        module, attr = _LAZY[name]
        value = getattr(importlib.import_module(module), attr)
        globals()[name] = value
        return value
    if name in _SUBMODULES:
        return importlib.import_module(f"coverage_opt.{name}")
    raise AttributeError(f"module 'coverage_opt' has no attribute {name!r}")


def __dir__() -> list[str]:
    """The public names of the package, for ``dir(coverage_opt)`` and completion.

    Returns
    -------
    list of str
        :data:`__all__` and the subpackages, sorted.
    """
    return sorted([*__all__, *_SUBMODULES])


# the Gymnasium env id, registered once gymnasium is imported (imports neither)
from coverage_opt.rl.registration import install as _install_env  # noqa: E402

_install_env()
