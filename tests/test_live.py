"""Live planning (coverage_opt.live): causality, the deadline, the two rates, replays,
the run file, ROS bags in and out, and ``coverage-opt live``.

No test asserts a wall-clock time: the properties are structural (which frames a
decision read, that a late decision is replaced by stay and counted, that every move
is legal and keeps the collision distance across goal changes, that a bag written
with rosbags replays and its output reads back)."""

from __future__ import annotations

import json
import time
from types import SimpleNamespace

import numpy as np
import pytest

from coverage_opt.cli import main
from coverage_opt.errors import FutureFrameError, InvalidParameterError
from coverage_opt.interpolation.base import Interpolator
from coverage_opt.interpolation.core import apply_action
from coverage_opt.interpolation.moves import Steps
from coverage_opt.live import GoalPolicy, LivePlanner, replay
from coverage_opt.live.replay import load_live_run, scene_frames
from problems import make_scene

NO_GOAL = GoalPolicy(every_s=None, initial="start")


@pytest.fixture(scope="module")
def scene():
    return make_scene(frames=40, points=300)


def _frames(scene, n):
    return list(scene_frames(scene, stop=n))


class _Peek(Interpolator):
    """Stays; reads the frame ``ahead`` frames after the current one."""

    name = "peek"

    def __init__(self, ahead=0):
        self.ahead = ahead
        self.read = []

    def act(self, frame, poses):
        self.ctx.scene.points[frame + self.ahead]
        self.read.append(frame + self.ahead)
        return -1


class _Slow(Interpolator):
    """Moves camera 0 along -x, taking ``delay`` seconds a decision."""

    name = "slow"

    def __init__(self, delay):
        self.delay = delay

    def act(self, frame, poses):
        time.sleep(self.delay)
        return 1


@pytest.mark.fast
def test_the_planner_reads_only_frames_already_seen(scene):
    peek = _Peek(0)
    with LivePlanner(method=peek, goal=NO_GOAL, deadline_s=5.0) as pl:
        for fr in _frames(scene, 5):
            pl.step(fr)
    assert peek.read == [0, 1, 2, 3, 4]
    with LivePlanner(method=_Peek(1), goal=NO_GOAL, deadline_s=5.0) as pl:
        with pytest.raises(FutureFrameError, match="has not arrived"):
            for fr in _frames(scene, 3):
                pl.step(fr)


@pytest.mark.fast
def test_a_late_decision_is_stay_counted_and_never_blocks(scene):
    # deadline 0: every decision is late, so every command is stay, and counted
    with LivePlanner(method="st", goal=NO_GOAL, deadline_s=0.0) as pl:
        cmds = [pl.step(fr) for fr in _frames(scene, 6)]
    assert all(c.late and c.action == -1 for c in cmds)
    assert pl.deadline_misses == 6
    # a decision far slower than the deadline: the frames after it do not wait for it
    with LivePlanner(method=_Slow(0.3), goal=NO_GOAL, deadline_s=0.01) as pl:
        cmds = [pl.step(fr) for fr in _frames(scene, 4)]
        assert pl.record.busy_frames >= 1  # frames taken while the late one still ran
    assert all(c.late and c.action == -1 for c in cmds)
    assert np.allclose(cmds[-1].poses[:, [0, 1, 3, 4]], cmds[0].poses[:, [0, 1, 3, 4]])


@pytest.mark.fast
def test_non_causal_interpolators_are_refused_and_their_causal_mode_runs(scene):
    from coverage_opt.interpolation.graph import GraphPlanner
    from coverage_opt.interpolation.registry import get_interpolator_class

    with pytest.raises(InvalidParameterError, match="reads future frames"):
        LivePlanner(method="graph", goal=NO_GOAL)
    assert not get_interpolator_class("graph").causal
    assert GraphPlanner(causal=True).causal
    for name in ("st", "sd", "sv", "rh", "replan"):
        assert get_interpolator_class(name).causal
    with LivePlanner(method="graph", causal_mode=True, goal=NO_GOAL, deadline_s=5.0) as pl:
        for fr in _frames(scene, 3):
            pl.step(fr)
    assert pl.method == "graph"
    # offline tables say which rows are causal
    from coverage_opt.interpolation import interpolate

    assert interpolate(scene, "st", goal="table1", n_frames=3).summary["causal"] is True


def _pair_distances(poses):
    d = np.linalg.norm(poses[:, None, :3] - poses[None, :, :3], axis=2)
    return d[~np.eye(len(poses), dtype=bool)]


def test_goal_changes_keep_every_move_legal_and_apart(scene):
    """The slow loop hands over goals (forced here by waiting for the worker between
    frames); every command is a legal move on the frame's wall and no two cameras
    come closer than d_col."""
    pol = GoalPolicy(every_s=0.05, solver="greedy", max_iter=5, initial="solve")
    frames = _frames(scene, 30)
    with LivePlanner(method="rh", goal=pol, deadline_s=5.0, wall=scene.wall) as pl:
        prev = pl.wall.place(pl.start, frames[0].wall_offset)
        steps = None
        for fr in frames:
            cmd = pl.step(fr)
            steps = steps or pl._steps
            # the command is exactly what the stepping core makes of its action
            new, legal = apply_action(prev, cmd.action, steps, scene.wall, fr.wall_offset,
                                      pl.camera.d_col)
            assert legal and np.allclose(new, cmd.poses)
            assert _pair_distances(cmd.poses).min() >= pl.camera.d_col
            prev = pl.wall.place(cmd.poses, fr.wall_offset)
            pl.wait_for_goal(timeout=60)
        updates = pl.record.goal_updates
    assert len(updates) >= 3  # the start-time goal and at least two handovers
    assert sum(c.goal_changed for c in pl.record.commands) == len(updates)
    assert all(u["age_s"] >= 0 and u["solved_for"] <= u["frame"] for u in updates)
    assert isinstance(steps, Steps)


@pytest.mark.fast
def test_replay_writes_a_run_file_the_other_commands_read(scene, tmp_path):
    from coverage_opt.interpolation import load_run
    from coverage_opt.io.export_poses import load_goal

    run = replay(scene, method="sv", goal=NO_GOAL, speed=None, frames="5:25",
                 deadline_s=5.0)
    assert run.n_frames == 20 and run.live["first_frame"] == 5
    path = tmp_path / "live.json"
    run.save(path)
    back = load_run(path)
    assert back.n_frames == 20 and back.method == "sv"
    live = load_live_run(path)
    assert live.deadline_misses == 0 and len(live.latency_s) == 20
    assert np.all(np.diff(live.stamps) > 0)
    poses, ids, _ = load_goal(path)  # export-poses reads a run: its last poses
    assert np.allclose(poses, run.poses[-1]) and ids == list(range(6))


def test_cli_live_replays_the_scene_and_refuses_bad_usage(tmp_path, capsys):
    out = tmp_path / "run.json"
    assert main(["live", "--method", "st", "--frames", "0:12", "--no-wait",
                 "--no-goal-updates", "-o", str(out)]) == 0
    line = capsys.readouterr().out
    assert "live st: 12 frames" in line and "deadline misses" in line
    data = json.loads(out.read_text())
    assert data["schema"] == "coverage-opt/run@1" and data["live"]["deadline_s"] == 0.03
    with pytest.raises(SystemExit) as exc:
        main(["live", "--bag", "x", "-o", str(tmp_path / "r.json")])
    assert exc.value.code == 2
    assert main(["live", "--method", "graph", "--frames", "0:3", "-o",
                 str(tmp_path / "g.json")]) == 1
    assert "reads future frames" in capsys.readouterr().err
    assert not (tmp_path / "g.json").exists()


# -- Rerun ----------------------------------------------------------------------------


@pytest.mark.fast
def test_rerun_logging_says_which_extra_it_needs(tmp_path, monkeypatch):
    import sys

    from coverage_opt.errors import SolverUnavailableError
    from coverage_opt.live.rerun_log import RerunLogger

    monkeypatch.setitem(sys.modules, "rerun", None)  # as if rerun-sdk were missing
    with pytest.raises(SolverUnavailableError, match=r"coverage-opt\[rerun\]"):
        RerunLogger(tmp_path / "x.rrd")


def test_live_logs_a_rerun_recording(tmp_path, capsys):
    pytest.importorskip("rerun")
    rrd = tmp_path / "live.rrd"
    assert main(["live", "--method", "st", "--frames", "0:5", "--no-wait",
                 "--no-goal-updates", "--rerun", str(rrd), "-o", str(tmp_path / "r.json")]) == 0
    assert rrd.stat().st_size > 0


# -- ROS bags -------------------------------------------------------------------------

rosbags = pytest.importorskip("rosbags")


def _msg(ts, points, *, fields=("x", "y", "z"), dtype="<f4", pad=0, height=1,
         bigendian=False):
    """A PointCloud2 of ``points`` (rows of the fields' values)."""
    field = ts.types["sensor_msgs/msg/PointField"]
    size = np.dtype(dtype).itemsize
    step = size * len(fields) + pad
    n = len(points) // height
    arr = np.zeros((len(points), step), dtype=np.uint8)
    arr[:, : size * len(fields)] = np.ascontiguousarray(
        np.asarray(points, dtype=dtype)).view(np.uint8).reshape(len(points), -1)
    code = {"f4": 7, "f8": 8}[np.dtype(dtype).str[1:]]
    from coverage_opt.live.bags import _header

    return ts.types["sensor_msgs/msg/PointCloud2"](
        header=_header(ts, 5, "world"), height=height, width=n,
        fields=[field(name=f, offset=size * i, datatype=code, count=1)
                for i, f in enumerate(fields)],
        is_bigendian=bigendian, point_step=step, row_step=step * n,
        data=arr.reshape(-1), is_dense=False)


@pytest.mark.fast
def test_pointcloud2_is_decoded_vectorised_nan_points_dropped():
    from coverage_opt.live.bags import _typestore, decode_pointcloud2

    ts = _typestore()
    pts = np.array([[1.0, 2, 3], [np.nan, 0, 0], [4, 5, 6], [7, 8, np.inf]])
    got, normals, dropped = decode_pointcloud2(_msg(ts, pts))
    assert np.allclose(got, pts[[0, 2]]) and normals is None and dropped == 2
    # float64, big-endian, padded points, two rows; with normals
    six = np.array([[1.0, 2, 3, 0, 0, 2], [4, 5, 6, 0, 3, 0]])
    names = ("x", "y", "z", "normal_x", "normal_y", "normal_z")
    got, normals, dropped = decode_pointcloud2(
        _msg(ts, six, fields=names, dtype=">f8", pad=4, height=2, bigendian=True))
    assert np.allclose(got, six[:, :3]) and dropped == 0
    assert np.allclose(normals, [[0, 0, 1], [0, 1, 0]])
    with pytest.raises(InvalidParameterError, match="lacks"):
        decode_pointcloud2(_msg(ts, pts[:, :2], fields=("x", "y")))


def test_a_rosbags_bag_replays_through_live_and_its_bag_out_reads_back(tmp_path, capsys):
    """The issue's done-when: a bag written by rosbags (PointCloud2 plus a PoseStamped
    tool) replays through coverage-opt live, and its --bag-out reads back with rosbags:
    one PoseArray per frame, stamped as the input, the poses of export-poses --format
    ros."""
    from rosbags.highlevel import AnyReader

    from coverage_opt.io.export_poses import to_ros
    from coverage_opt.live.bags import POSES_TOPIC, write_cloud_bag

    sc = make_scene(frames=16, points=250)
    frames = list(scene_frames(sc))
    # NaN points are dropped and counted (a LiveFrame refuses them: a stand-in here)
    bad = frames[3].points.copy()
    bad[7] = np.nan
    written = list(frames)
    written[3] = SimpleNamespace(points=bad, normals=None, tool_tip=frames[3].tool_tip,
                                 stamp=frames[3].stamp, stamp_ns=frames[3].stamp_ns)
    bag = write_cloud_bag(tmp_path / "in", written, normals=False)
    out, run_path = tmp_path / "out", tmp_path / "run.json"
    assert main(["live", "--bag", str(bag), "--cloud-topic", "/points", "--tool-topic",
                 "/tool", "--method", "st", "--no-wait", "--goal-every", "0.1",
                 "--scene-out", str(tmp_path / "frames.npz"),
                 "-o", str(run_path), "--bag-out", str(out)]) == 0
    assert "bag ->" in capsys.readouterr().out
    run = load_live_run(run_path)
    assert run.n_frames == 16 and run.live["normals_estimated"] == 16
    assert run.live["dropped_points"] == 1
    with AnyReader([out]) as reader:
        conns = [c for c in reader.connections if c.topic == POSES_TOPIC]
        assert [c.msgtype for c in conns] == ["geometry_msgs/msg/PoseArray"]
        msgs = [(t, reader.deserialize(raw, c.msgtype))
                for c, t, raw in reader.messages(connections=conns)]
    assert len(msgs) == 16
    for (log_ns, msg), fr, poses in zip(msgs, frames, run.poses):
        stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        assert stamp == fr.stamp_ns == log_ns
        want = to_ros(poses)["poses"]
        got = msg.poses
        assert len(got) == 6
        for g, w in zip(got, want):
            assert np.allclose([g.position.x, g.position.y, g.position.z],
                               [w["position"][k] for k in "xyz"])
            assert np.allclose([g.orientation.x, g.orientation.y, g.orientation.z,
                                g.orientation.w], [w["orientation"][k] for k in "xyzw"])
    # the frames replayed became a scene the run names (plot and view find it)
    assert run.to_dict()["scene"]["path"].endswith("frames.npz")
    # an existing --bag-out is refused before any work
    assert main(["live", "--bag", str(bag), "--cloud-topic", "/points", "--tool-topic",
                 "/tool", "--no-wait", "-o", str(tmp_path / "r2.json"),
                 "--bag-out", str(out)]) == 1
    assert "exists already" in capsys.readouterr().err


def test_bags_of_every_storage_read_the_same_frames(tmp_path):
    from coverage_opt.live.bags import bag_frames, write_cloud_bag

    sc = make_scene(frames=4, points=120)
    frames = list(scene_frames(sc))
    got = {}
    for name, storage in (("db3", "sqlite3"), ("mcap", "mcap"), ("one.bag", "sqlite3")):
        bag = write_cloud_bag(tmp_path / name, frames, storage=storage)
        got[name] = list(bag_frames(bag, "/points", "/tool"))
    for name, frs in got.items():
        assert len(frs) == 4, name
        for a, b in zip(frs, frames):
            assert np.allclose(a.points, b.points, atol=1e-3)  # float32 metres
            assert np.allclose(a.tool_tip, b.tool_tip, atol=1e-3)
            assert a.stamp_ns == b.stamp_ns and a.normals is not None
    # the storage file of a rosbag2 folder reads as the folder does
    db3 = next((tmp_path / "db3").glob("*.db3"))
    assert len(list(bag_frames(db3, "/points", "/tool"))) == 4


def test_tool_from_a_tf_frame_and_other_messages():
    from coverage_opt.live.bags import _tool_position, _typestore

    ts = _typestore()
    T = ts.types
    vec = T["geometry_msgs/msg/Vector3"](x=0.01, y=0.02, z=0.03)
    rot = T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
    from coverage_opt.live.bags import _header

    def tf(child):
        return T["geometry_msgs/msg/TransformStamped"](
            header=_header(ts, 1, "world"), child_frame_id=child,
            transform=T["geometry_msgs/msg/Transform"](translation=vec, rotation=rot))

    msg = T["tf2_msgs/msg/TFMessage"](transforms=[tf("camera"), tf("psm1_tool_tip")])
    assert np.allclose(_tool_position(msg, "tf2_msgs/msg/TFMessage", "psm1_tool_tip"),
                       [0.01, 0.02, 0.03])
    assert _tool_position(msg, "tf2_msgs/msg/TFMessage", "other") is None
    with pytest.raises(InvalidParameterError, match="tool's frame"):
        _tool_position(msg, "tf2_msgs/msg/TFMessage", None)
    assert np.allclose(_tool_position(tf("x"), "geometry_msgs/msg/TransformStamped", None),
                       [0.01, 0.02, 0.03])
    with pytest.raises(InvalidParameterError, match="is not geometry_msgs"):
        _tool_position(vec, "geometry_msgs/msg/Vector3", None)


def test_cli_live_replays_a_folder_of_clouds(tmp_path, capsys):
    g = np.mgrid[-60:61:10, -60:61:10].reshape(2, -1).T.astype(float)
    clouds = tmp_path / "clouds"
    clouds.mkdir()
    for f in range(6):
        z = 30 + f + 0.01 * (g ** 2).sum(axis=1)
        np.save(clouds / f"frame{f}.npy", np.column_stack([g, z]))
    out = tmp_path / "run.json"
    assert main(["live", "--clouds", str(clouds), "--method", "sv", "--no-wait",
                 "--no-goal-updates", "--frames", "1:5", "--scene-out",
                 str(tmp_path / "s.npz"), "-o", str(out)]) == 0
    assert "live sv: 4 frames" in capsys.readouterr().out
    run = load_live_run(out)
    assert run.live["normals_estimated"] == 4 and run.live["first_frame"] == 1
    from problems.scenes import load_scene

    assert load_scene(tmp_path / "s.npz").n_frames == 4
