"""Live planning: a causal planner fed one frame at a time, and replays of streams.

- :class:`LivePlanner` (:mod:`coverage_opt.live.planner`): ``step(frame) -> Command``
  under a hard per-frame deadline, a fast loop (the interpolator) and a slow loop
  (goal poses re-solved in a background worker process, :class:`GoalPolicy`);
- :class:`LiveFrame` and the causal scene views (:mod:`coverage_opt.live.frames`);
- :func:`replay` (:mod:`coverage_opt.live.replay`): a scene, a folder of clouds or
  a ROS bag replayed at wall-clock rate through a planner, a :class:`LiveRun` (a
  run file with the live record) back; what ``coverage-opt live`` does;
- ROS bags in and out (:mod:`coverage_opt.live.bags`; ``rosbags``, the extra ``ros``,
  is imported only when a bag is read or written);
- Rerun logging (:mod:`coverage_opt.live.rerun_log`, the extra ``rerun``).
"""

from __future__ import annotations

from coverage_opt.live.bags import PoseBagWriter, bag_frames, read_pose_bag, write_cloud_bag
from coverage_opt.live.frames import LiveFrame, LiveScene
from coverage_opt.live.planner import Command, GoalPolicy, LivePlanner
from coverage_opt.live.replay import LiveRun, cloud_frames, load_live_run, replay, scene_frames

__all__ = ["LivePlanner", "GoalPolicy", "Command", "LiveFrame", "LiveScene", "replay",
           "LiveRun", "load_live_run", "scene_frames", "cloud_frames", "bag_frames",
           "PoseBagWriter", "read_pose_bag", "write_cloud_bag"]
