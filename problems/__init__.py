"""Scenes, scenarios, point-cloud loaders and instance builders."""

from problems.clouds import cloud_scene
from problems.depth import Intrinsics, read_intrinsics, scene_from_depth
from problems.formats import load_cloud
from problems.instances import InstanceConfig, build_instance, check_poses, instance_candidates
from problems.normals import estimate_normals
from problems.scenes import DEFAULT_SCENE, Scene, load_scene, make_scene, save_scene
from problems.sequences import scene_from_clouds
from problems.table1 import goal_poses, initial_poses

__all__ = [
    "DEFAULT_SCENE", "Scene", "make_scene", "load_scene", "save_scene",
    "initial_poses", "goal_poses", "InstanceConfig", "build_instance", "check_poses",
    "instance_candidates", "load_cloud", "estimate_normals", "cloud_scene",
    "scene_from_clouds", "scene_from_depth", "read_intrinsics", "Intrinsics",
]
