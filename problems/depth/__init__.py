"""Depth and RGB-D recordings: depth frames with intrinsics, as datasets ship them.

- :mod:`~problems.depth.intrinsics`: :class:`Intrinsics` and :func:`read_intrinsics`
  (ROS CameraInfo YAML, Open3D JSON, COLMAP ``cameras.txt``, OpenCV FileStorage YAML,
  a plain K, StereoMIS's ini);
- :mod:`~problems.depth.images`: depth files (16-bit PNG, TIFF, NPY), the depth scale,
  invalid pixels, back-projection;
- :mod:`~problems.depth.poses`: per-frame camera-to-world poses (4 x 4 / 3 x 4 per
  line, TUM, LLFF, SCARED JSON);
- :mod:`~problems.depth.layouts`: :func:`open_recording` and the dataset layouts
  (``hamlyn``, ``scared``, ``endonerf``, ``stereomis``);
- :mod:`~problems.depth.scene`: :func:`scene_from_depth`, the frames through
  :func:`problems.sequences.scene_from_clouds`'s pipeline into a scene.
"""

from problems.depth.images import back_project, read_depth
from problems.depth.intrinsics import Intrinsics, read_intrinsics, read_opencv_yaml
from problems.depth.layouts import LAYOUTS, DepthFrame, DepthRecording, open_recording
from problems.depth.poses import llff_poses, read_pose_file
from problems.depth.scene import TISSUE_Z, default_transform, scene_from_depth

__all__ = ["Intrinsics", "read_intrinsics", "read_opencv_yaml", "read_depth", "back_project",
           "read_pose_file", "llff_poses", "LAYOUTS", "DepthFrame", "DepthRecording",
           "open_recording", "scene_from_depth", "default_transform", "TISSUE_Z"]
