"""ROS bags in and out (the optional extra ``ros``: the ``rosbags`` library).

**In** (:func:`bag_frames`): a ROS 2 bag (a rosbag2 folder, or its ``.db3`` or
``.mcap`` file) or a ROS 1 ``.bag``, read with ``rosbags.highlevel.AnyReader``.
Every message of the cloud topic (``sensor_msgs/PointCloud2``) is a frame; its points
are decoded in one vectorised step (a numpy structured view of the message's bytes:
``x``, ``y``, ``z`` and, when all three are fields, ``normal_x``, ``normal_y``,
``normal_z``; any numeric field type, either byte order, padded rows); points with a
NaN or infinite coordinate are dropped and counted. The tool tip is the newest
message of the tool topic logged at or before the cloud: a
``geometry_msgs/PoseStamped`` (its position), ``PointStamped``, ``TransformStamped``
or a ``tf2_msgs/TFMessage`` (the transform whose ``child_frame_id`` is
``tool_frame``). A cloud that comes before any tool message is skipped. ROS is in
metres (REP 103); frames come out in mm, stamped with the cloud's header stamp.

**Out** (:class:`PoseBagWriter`): a ROS 2 bag (rosbag2, sqlite3 storage, a new
folder) with one ``geometry_msgs/msg/PoseArray`` per frame on
``/coverage_opt/camera_poses``, its header stamp the input frame's and its log time
the input's, the poses of ``coverage-opt export-poses --format ros``
(:func:`coverage_opt.io.export_poses.to_ros`: each camera's optical frame, metres,
quaternion scalar last). :func:`read_pose_bag` reads such a bag back;
:func:`write_cloud_bag` writes the input kind of bag (for tests and examples).
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from coverage_opt.errors import InvalidFileError, InvalidParameterError, SolverUnavailableError
from coverage_opt.live.frames import LiveFrame

__all__ = ["bag_frames", "decode_pointcloud2", "PoseBagWriter", "read_pose_bag",
           "write_cloud_bag", "POSES_TOPIC", "M_TO_MM"]

#: The topic of :class:`PoseBagWriter`'s pose arrays.
POSES_TOPIC = "/coverage_opt/camera_poses"
M_TO_MM = 1000.0
#: numpy dtypes of sensor_msgs/PointField's datatypes.
_FIELD_TYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}
_NORMALS = ("normal_x", "normal_y", "normal_z")


def _rosbags() -> Any:
    try:
        import rosbags  # noqa: F401
    except ImportError:
        raise SolverUnavailableError("ROS bags need the rosbags library: pip install "
                                     "'coverage-opt[ros]'") from None
    import rosbags

    return rosbags


def _typestore(ros1: bool = False) -> Any:
    _rosbags()
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)


def _stamp_ns(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def decode_pointcloud2(msg: Any) -> tuple[np.ndarray, np.ndarray | None, int]:
    """Points (and normals, when the message has them) of a ``PointCloud2``, vectorised.

    Parameters
    ----------
    msg : sensor_msgs/PointCloud2
        A deserialised message (``fields``, ``point_step``, ``row_step``, ``width``,
        ``height``, ``is_bigendian``, ``data``).

    Returns
    -------
    points : ndarray (N, 3)
        The finite points, in the message's unit (metres in ROS).
    normals : ndarray (N, 3) or None
        Their unit normals when the message has ``normal_x/y/z`` (None otherwise, or
        when some are zero).
    dropped : int
        Points dropped for a NaN or infinite coordinate (or normal).

    Raises
    ------
    InvalidParameterError
        When ``x``, ``y`` or ``z`` is missing, of an unknown type, or the data is
        shorter than the header says.
    """
    fields = {f.name: f for f in msg.fields}
    names = ["x", "y", "z"]
    missing = [n for n in names if n not in fields]
    if missing:
        raise InvalidParameterError(f"PointCloud2 lacks the fields {missing}")
    has_normals = all(n in fields for n in _NORMALS)
    if has_normals:
        names += list(_NORMALS)
    order = ">" if msg.is_bigendian else "<"
    formats = []
    for n in names:
        f = fields[n]
        if int(f.datatype) not in _FIELD_TYPES:
            raise InvalidParameterError(f"PointCloud2 field {n!r} has unknown datatype "
                                        f"{f.datatype}")
        formats.append(order + _FIELD_TYPES[int(f.datatype)])
    step = int(msg.point_step)
    dtype = np.dtype({"names": names, "formats": formats,
                      "offsets": [int(fields[n].offset) for n in names], "itemsize": step})
    width, height = int(msg.width), int(msg.height)
    data = np.asarray(msg.data, dtype=np.uint8).reshape(-1)
    row = int(msg.row_step)
    if data.size < row * (height - 1) + width * step:
        raise InvalidParameterError(f"PointCloud2 data has {data.size} bytes, fewer than "
                                    f"{height} rows of {width} points of {step} bytes")
    if height > 1 and row != width * step:
        data = np.ascontiguousarray(data[: row * height].reshape(height, row)[:, : width * step])
    rec = np.frombuffer(np.ascontiguousarray(data).data, dtype=dtype, count=width * height)
    pts = np.column_stack([rec["x"], rec["y"], rec["z"]]).astype(float)
    ok = np.isfinite(pts).all(axis=1)
    normals = None
    if has_normals:
        nrm = np.column_stack([rec[n] for n in _NORMALS]).astype(float)
        ok &= np.isfinite(nrm).all(axis=1)
        nrm = nrm[ok]
        length = np.linalg.norm(nrm, axis=1)
        if length.size and np.all(length > 0):
            normals = nrm / length[:, None]
    return pts[ok], normals, int(ok.size - ok.sum())


def _tool_position(msg: Any, msgtype: str, tool_frame: str | None) -> np.ndarray | None:
    """The tool tip (metres) a tool message gives, or None (a tf without the frame)."""
    name = msgtype.replace("/msg/", "/")
    if name == "geometry_msgs/PoseStamped":
        p = msg.pose.position
    elif name == "geometry_msgs/PointStamped":
        p = msg.point
    elif name == "geometry_msgs/TransformStamped":
        p = msg.transform.translation
    elif name == "tf2_msgs/TFMessage":
        if tool_frame is None:
            raise InvalidParameterError("a tf tool topic needs the tool's frame "
                                        "(tool_frame, --tool-frame)")
        for t in msg.transforms:
            if t.child_frame_id.strip("/") == tool_frame.strip("/"):
                p = t.transform.translation
                break
        else:
            return None
    else:
        raise InvalidParameterError(
            f"tool topic type {msgtype} is not geometry_msgs/PoseStamped, PointStamped, "
            "TransformStamped or tf2_msgs/TFMessage")
    return np.array([p.x, p.y, p.z], dtype=float)


def bag_frames(path: str | os.PathLike[str], cloud_topic: str, tool_topic: str, *,
               tool_frame: str | None = None, stats: dict[str, int] | None = None
               ) -> Iterator[LiveFrame]:
    """The frames of a ROS bag: one a ``PointCloud2`` message (module docstring).

    Parameters
    ----------
    path : str or path-like
        A rosbag2 folder, ``.db3`` or ``.mcap`` file, or a ROS 1 ``.bag``.
    cloud_topic : str
        The ``sensor_msgs/PointCloud2`` topic.
    tool_topic : str
        The tool's topic (PoseStamped, PointStamped, TransformStamped, or tf).
    tool_frame : str, optional
        The tool's ``child_frame_id`` on a tf topic.
    stats : dict, optional
        Filled with ``clouds``, ``skipped_no_tool`` and ``dropped_points``.

    Yields
    ------
    LiveFrame
        Points (mm) and normals when the cloud has them, the tool tip (mm), the
        header stamp (``stamp`` in s, ``stamp_ns``), the log time in
        ``meta["log_ns"]`` and the NaN points dropped.

    Raises
    ------
    InvalidFileError
        When the bag cannot be read or lacks a topic.
    """
    _rosbags()
    from rosbags.highlevel import AnyReader

    p = Path(path)
    if not p.exists():
        raise InvalidFileError(path, "no such file or folder")
    ros1 = p.suffix == ".bag"
    counts = {"clouds": 0, "skipped_no_tool": 0, "dropped_points": 0}
    try:
        reader = AnyReader([p], default_typestore=_typestore(ros1))
        reader.open()
    except Exception as exc:  # noqa: BLE001 - rosbags' errors, one line
        raise InvalidFileError(path, f"cannot be read as a ROS bag: {exc}") from None
    try:
        topics = {c.topic: c for c in reader.connections}
        for t, what in ((cloud_topic, "cloud"), (tool_topic, "tool")):
            if t not in topics:
                raise InvalidFileError(path, f"has no {what} topic {t!r} (topics: "
                                             f"{', '.join(sorted(topics)) or 'none'})")
        if topics[cloud_topic].msgtype.replace("/msg/", "/") != "sensor_msgs/PointCloud2":
            raise InvalidFileError(path, f"topic {cloud_topic!r} is "
                                         f"{topics[cloud_topic].msgtype}, not PointCloud2")
        conns = [c for c in reader.connections if c.topic in (cloud_topic, tool_topic)]
        tip = None
        # a cloud waits until a later log time shows up, so that a tool message logged at
        # the same instant (merged in either order) counts as before it
        held: list[tuple[int, bytes, str]] = []

        def frame(log_ns: int, raw: bytes, msgtype: str) -> LiveFrame | None:
            if tip is None:
                counts["skipped_no_tool"] += 1
                return None
            msg: Any = reader.deserialize(raw, msgtype)
            pts, nrm, dropped = decode_pointcloud2(msg)
            counts["clouds"] += 1
            counts["dropped_points"] += dropped
            ns = _stamp_ns(msg.header)
            if stats is not None:
                stats.update(counts)
            return LiveFrame(pts * M_TO_MM, tip * M_TO_MM, ns / 1e9, normals=nrm,
                             stamp_ns=ns, dropped=dropped,
                             meta={"log_ns": int(log_ns), "frame_id": msg.header.frame_id})

        for conn, log_ns, raw in reader.messages(connections=conns):
            while held and held[0][0] < log_ns:
                out = frame(*held.pop(0))
                if out is not None:
                    yield out
            if conn.topic == tool_topic:
                msg: Any = reader.deserialize(raw, conn.msgtype)
                got = _tool_position(msg, conn.msgtype, tool_frame)
                if got is not None:
                    tip = got
            else:
                held.append((int(log_ns), bytes(raw), conn.msgtype))
        while held:
            out = frame(*held.pop(0))
            if out is not None:
                yield out
    finally:
        reader.close()
        if stats is not None:
            stats.update(counts)


def _ros_msg(ts: Any, name: str, **kw: Any) -> Any:
    return ts.types[name](**kw)


def _header(ts: Any, ns: int, frame_id: str) -> Any:
    import dataclasses

    t = _ros_msg(ts, "builtin_interfaces/msg/Time", sec=int(ns // 1_000_000_000),
                 nanosec=int(ns % 1_000_000_000))
    cls = ts.types["std_msgs/msg/Header"]
    extra = {"seq": 0} if "seq" in {f.name for f in dataclasses.fields(cls)} else {}  # ROS 1
    return cls(stamp=t, frame_id=frame_id, **extra)


class PoseBagWriter:
    """Writes the camera poses of a live run into a new ROS 2 bag (module docstring).

    The bag is written into a hidden folder beside ``path`` and renamed to ``path``
    on :meth:`close`, so a failed run leaves no bag.

    Parameters
    ----------
    path : str or path-like
        The bag folder to create (must not exist).
    topic : str
        The pose arrays' topic.
    frame_id : str
        Their ``header.frame_id``.

    Raises
    ------
    InvalidFileError
        When ``path`` exists already or its folder does not.
    """

    def __init__(self, path: str | os.PathLike[str], topic: str = POSES_TOPIC,
                 frame_id: str = "world"):
        _rosbags()
        self.path = Path(path)
        if self.path.exists() or self.path.is_symlink():
            raise InvalidFileError(path, "exists already (a ROS 2 bag is a new folder)")
        if not self.path.parent.is_dir():
            raise InvalidFileError(path, f"its folder {self.path.parent} does not exist")
        self.topic, self.frame_id = topic, frame_id
        # rosbag2 names its storage file after the folder: write <hidden>/<name>
        self._dir = self.path.parent / f".{self.path.name}.partial-{os.getpid()}"
        if self._dir.exists():
            shutil.rmtree(self._dir)
        self._tmp = self._dir / self.path.name
        self._writer: Any = None
        self._conn: Any = None
        self._ts = _typestore()
        self.count = 0

    def _open(self) -> None:
        from rosbags.rosbag2 import Writer

        self._dir.mkdir()
        self._writer = Writer(self._tmp, version=9)
        self._writer.open()
        self._conn = self._writer.add_connection(self.topic, "geometry_msgs/msg/PoseArray",
                                                 typestore=self._ts)

    def add(self, frame: LiveFrame, command: Any) -> None:
        """Write the poses after ``command`` as the pose array of ``frame``.

        Parameters
        ----------
        frame : LiveFrame
            The input frame (its ``stamp_ns``, else its stamp, and its log time
            ``meta["log_ns"]``, else the stamp).
        command : Command
            The planner's command (its ``poses``, mm and rad).
        """
        from coverage_opt.io.export_poses import to_ros

        if self._writer is None:
            self._open()
        ts = self._ts
        ns = frame.stamp_ns if frame.stamp_ns is not None else int(round(frame.stamp * 1e9))
        log_ns = int(frame.meta.get("log_ns", ns))
        poses = []
        for p in to_ros(command.poses)["poses"]:
            pos = _ros_msg(ts, "geometry_msgs/msg/Point", **p["position"])
            q = _ros_msg(ts, "geometry_msgs/msg/Quaternion", **p["orientation"])
            poses.append(_ros_msg(ts, "geometry_msgs/msg/Pose", position=pos, orientation=q))
        msg = _ros_msg(ts, "geometry_msgs/msg/PoseArray", header=_header(ts, ns, self.frame_id),
                       poses=poses)
        self._writer.write(self._conn, log_ns,
                           ts.serialize_cdr(msg, "geometry_msgs/msg/PoseArray"))
        self.count += 1

    def close(self) -> Path:
        """Finish the bag and move it to ``path``.

        Returns
        -------
        Path
            The bag folder.
        """
        if self._writer is None:
            self._open()
        self._writer.close()
        os.replace(self._tmp, self.path)
        shutil.rmtree(self._dir, ignore_errors=True)
        return self.path

    def abort(self) -> None:
        """Drop the partial bag."""
        if self._writer is not None:
            try:
                self._writer.close()
            except Exception:  # noqa: BLE001 - the bag is dropped anyway
                pass
        shutil.rmtree(self._dir, ignore_errors=True)


def read_pose_bag(path: str | os.PathLike[str], topic: str = POSES_TOPIC
                  ) -> list[tuple[int, int, np.ndarray]]:
    """The pose arrays of a bag :class:`PoseBagWriter` wrote.

    Parameters
    ----------
    path : str or path-like
        The bag.
    topic : str
        The pose arrays' topic.

    Returns
    -------
    list of tuple
        Per message: log time (ns), header stamp (ns) and an array (N_C, 7) of
        ``x, y, z`` (m) and the quaternion ``x, y, z, w``.
    """
    _rosbags()
    from rosbags.highlevel import AnyReader

    out = []
    with AnyReader([Path(path)], default_typestore=_typestore()) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        for conn, log_ns, raw in reader.messages(connections=conns):
            msg: Any = reader.deserialize(raw, conn.msgtype)
            arr = np.array([[p.position.x, p.position.y, p.position.z, p.orientation.x,
                             p.orientation.y, p.orientation.z, p.orientation.w]
                            for p in msg.poses], dtype=float)
            out.append((int(log_ns), _stamp_ns(msg.header), arr))
    return out


def _cloud_msg(ts: Any, points_m: np.ndarray, normals: np.ndarray | None, ns: int,
               frame_id: str) -> Any:
    field = ts.types["sensor_msgs/msg/PointField"]
    names = ["x", "y", "z"] + (list(_NORMALS) if normals is not None else [])
    cols = [points_m] + ([normals] if normals is not None else [])
    data = np.ascontiguousarray(np.hstack(cols).astype("<f4"))
    fields = [field(name=n, offset=4 * i, datatype=7, count=1) for i, n in enumerate(names)]
    step = 4 * len(names)
    n = int(points_m.shape[0])
    return ts.types["sensor_msgs/msg/PointCloud2"](
        header=_header(ts, ns, frame_id), height=1, width=n, fields=fields,
        is_bigendian=False, point_step=step, row_step=step * n,
        data=data.view(np.uint8).reshape(-1), is_dense=bool(np.isfinite(data).all()))


def write_cloud_bag(path: str | os.PathLike[str], frames: Iterable[LiveFrame], *,
                    cloud_topic: str = "/points", tool_topic: str = "/tool",
                    storage: str = "sqlite3", normals: bool = True,
                    frame_id: str = "world") -> Path:
    """Write frames as a bag of the kind :func:`bag_frames` reads: ``PointCloud2``
    (float32 x, y, z and normals, metres) and a ``PoseStamped`` tool per frame.

    Parameters
    ----------
    path : str or path-like
        A new rosbag2 folder, or a ``.bag`` file name for ROS 1.
    frames : iterable of LiveFrame
        The frames (mm).
    cloud_topic, tool_topic : str
        The topics.
    storage : {"sqlite3", "mcap"}
        The rosbag2 storage (ROS 2 only).
    normals : bool
        Write the frames' normals (when they have them).
    frame_id : str
        The messages' ``header.frame_id``.

    Returns
    -------
    Path
        The bag.
    """
    _rosbags()
    p = Path(path)
    ros1 = p.suffix == ".bag"
    ts = _typestore(ros1)
    if ros1:
        from rosbags.rosbag1 import Writer as Writer1

        writer: Any = Writer1(p)
        ser = ts.serialize_ros1
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer

        plugin = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}.get(storage)
        if plugin is None:
            raise InvalidParameterError(f"storage must be sqlite3 or mcap, got {storage!r}")
        writer = Writer(p, version=9, storage_plugin=plugin)
        ser = ts.serialize_cdr
    pc_type, tool_type = "sensor_msgs/msg/PointCloud2", "geometry_msgs/msg/PoseStamped"
    with writer:
        c_cloud = writer.add_connection(cloud_topic, pc_type, typestore=ts)
        c_tool = writer.add_connection(tool_topic, tool_type, typestore=ts)
        for fr in frames:
            ns = fr.stamp_ns if fr.stamp_ns is not None else int(round(fr.stamp * 1e9))
            tip = fr.tool_tip / M_TO_MM
            pose = ts.types["geometry_msgs/msg/Pose"](
                position=ts.types["geometry_msgs/msg/Point"](x=float(tip[0]), y=float(tip[1]),
                                                             z=float(tip[2])),
                orientation=ts.types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0,
                                                                     w=1.0))
            tool = ts.types[tool_type](header=_header(ts, ns, frame_id), pose=pose)
            writer.write(c_tool, ns, ser(tool, tool_type))
            nrm = fr.normals if normals else None
            cloud = _cloud_msg(ts, fr.points / M_TO_MM, nrm, ns, frame_id)
            writer.write(c_cloud, ns, ser(cloud, pc_type))
    return p
