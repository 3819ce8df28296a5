"""The JSON files of the project's conventions (docs/formats.rst), read and written with schema checks.

Writers go through :func:`atomic_write` (a temporary file in the same folder,
renamed on success), so a failure never leaves a damaged output file. Readers raise
:class:`~coverage_opt.errors.InvalidFileError` naming the file and the problem.

The modules: :mod:`~coverage_opt.io.strict_json` (the JSON parser and writer, field
checks), :mod:`~coverage_opt.io.instances`, :mod:`~coverage_opt.io.solutions` and
:mod:`~coverage_opt.io.poses`, :mod:`~coverage_opt.io.cameras` and
:mod:`~coverage_opt.io.scenes` (one file type each).
"""

from coverage_opt.files import atomic_path, atomic_write
from coverage_opt.io.cameras import (
    CAMERA_SCHEMA,
    camera_from_dict,
    camera_to_dict,
    load_camera,
    save_camera,
)
from coverage_opt.io.instances import (
    INSTANCE_SCHEMA,
    instance_from_dict,
    instance_to_dict,
    load_instance,
    load_instance_npz,
    save_instance,
    write_instance_json,
)
from coverage_opt.io.poses import (
    POSE_CONVENTIONS,
    POSES_SCHEMA,
    goal_fields,
    goal_search,
    load_poses,
    poses_from_dict,
    poses_to_dict,
    save_poses,
)
from coverage_opt.io.scenes import SCENE_SCHEMA, read_scene_npz, write_scene_npz
from coverage_opt.io.solutions import (
    SOLUTION_SCHEMA,
    load_solution,
    save_solution,
    solution_from_dict,
    solution_to_dict,
)
from coverage_opt.io.strict_json import jsonable, loads_strict, number_array, read_json, write_json

#: Schema id of the run files of ``coverage-opt interpolate``.
RUN_SCHEMA = "coverage-opt/run@1"

__all__ = [
    "INSTANCE_SCHEMA", "SOLUTION_SCHEMA", "POSES_SCHEMA", "RUN_SCHEMA",
    "atomic_path", "atomic_write", "write_json", "read_json",
    "instance_to_dict", "instance_from_dict", "save_instance", "load_instance",
    "load_instance_npz", "loads_strict", "number_array", "write_instance_json",
    "solution_to_dict", "solution_from_dict", "save_solution", "load_solution",
    "poses_to_dict", "poses_from_dict", "save_poses", "load_poses", "POSE_CONVENTIONS",
    "camera_to_dict", "goal_search", "goal_fields", "jsonable", "SCENE_SCHEMA", "read_scene_npz",
    "write_scene_npz", "CAMERA_SCHEMA", "camera_from_dict", "load_camera", "save_camera",
]
