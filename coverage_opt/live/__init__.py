"""Live planning: a causal planner fed one frame at a time, and replays of streams.

- :class:`LivePlanner` (:mod:`coverage_opt.live.planner`): ``step(frame) -> Command``
  under a hard per-frame deadline, a fast loop (the interpolator) and a slow loop
  (goal poses re-solved in a background worker process, :class:`GoalPolicy`);
- :class:`LiveFrame` and the causal scene views (:mod:`coverage_opt.live.frames`);
- :func:`replay` (:mod:`coverage_opt.live.replay`): a scene, a folder of clouds or
  a ROS bag replayed at wall-clock rate through a planner, a :class:`LiveRun` (a
  run file with the live record) back; what ``coverage-opt live`` does;
- ROS bags in and out (:mod:`coverage_opt.live.bags`, the optional extra ``ros``).
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = ["LivePlanner", "GoalPolicy", "Command", "LiveFrame", "LiveScene", "replay",
           "LiveRun", "load_live_run", "scene_frames", "cloud_frames", "bag_frames",
           "write_pose_bag", "read_pose_bag"]

_WHERE = {
    "LivePlanner": "planner", "GoalPolicy": "planner", "Command": "planner",
    "LiveFrame": "frames", "LiveScene": "frames",
    "replay": "replay", "LiveRun": "replay", "load_live_run": "replay",
    "scene_frames": "replay", "cloud_frames": "replay",
    "bag_frames": "bags", "write_pose_bag": "bags", "read_pose_bag": "bags",
}


def __getattr__(name: str) -> Any:
    """Import a name from its module on first use (the bag readers need ``rosbags``
    only when used).

    Parameters
    ----------
    name : str
        One of :data:`__all__`.

    Returns
    -------
    object
        The name's object.
    """
    mod = _WHERE.get(name)
    if mod is None:
        raise AttributeError(f"module 'coverage_opt.live' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"coverage_opt.live.{mod}"), name)
    globals()[name] = value
    return value
