"""Frames of a stream and the scene a live planner's interpolator sees.

A :class:`LiveFrame` is what arrives from the cameras at one instant: the points
(normals optional), the tool tip and a timestamp. :class:`LiveScene` keeps the last
few frames that have arrived and nothing else; an interpolator reads it through a
:class:`SceneView`, which numbers frames from the frame the interpolator was reset
on (its frame 0) and refuses, with :class:`~coverage_opt.errors.FutureFrameError`,
any frame that has not arrived yet. A view in *fill* mode (the causal mode of an
interpolator that reads future frames) answers such a read with the newest frame
instead: the current frame stands for the future.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from coverage_opt.errors import FutureFrameError, InvalidParameterError
from coverage_opt.geometry import Wall

__all__ = ["LiveFrame", "LiveScene", "SceneView", "KEEP_FRAMES", "ExpiredFrameError"]

#: Frames a :class:`LiveScene` keeps (the newest ones); the interpolators read the
#: current frame and at most a few before it.
KEEP_FRAMES = 64


class ExpiredFrameError(FutureFrameError):
    """A frame that has arrived but is no longer kept (a decision that ran late)."""


@dataclass
class LiveFrame:
    """One frame of a stream.

    Parameters
    ----------
    points : array_like (N, 3)
        The cloud (mm), N >= 3.
    tool_tip : array_like (3,)
        The tool tip (mm).
    stamp : float
        Time of the frame (s); stamps increase along a stream.
    normals : array_like (N, 3), optional
        Unit normals; estimated (:func:`problems.normals.estimate_normals`) when missing.
    wall_offset : float
        The wall's breathing offset at the frame (mm; 0 for a stream that does not say).
    stamp_ns : int, optional
        The source's own stamp in nanoseconds (a ROS header stamp), kept for outputs
        that must repeat it (``--bag-out``).
    dropped : int
        Points the source dropped from this frame (NaN coordinates).

    Examples
    --------
    >>> f = LiveFrame(np.zeros((3, 3)), [0.0, 0.0, 10.0], 0.5)
    >>> f.n_points, f.normals is None
    (3, True)
    """

    points: Any
    tool_tip: Any
    stamp: float
    normals: Any = None
    wall_offset: float = 0.0
    stamp_ns: int | None = None
    dropped: int = 0
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        p = np.asarray(self.points, dtype=float)
        if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 3:
            raise InvalidParameterError(f"frame points must have shape (N, 3) with N >= 3, "
                                        f"got {p.shape}")
        if not np.all(np.isfinite(p)):
            raise InvalidParameterError("frame points contain NaN or infinite values")
        t = np.asarray(self.tool_tip, dtype=float).reshape(-1)
        if t.shape != (3,) or not np.all(np.isfinite(t)):
            raise InvalidParameterError(f"frame tool_tip must be 3 finite numbers, got {t!r}")
        if self.normals is not None:
            n = np.asarray(self.normals, dtype=float)
            if n.shape != p.shape or not np.all(np.isfinite(n)):
                raise InvalidParameterError(f"frame normals must have the points' shape "
                                            f"{p.shape} and be finite")
            self.normals = n
        self.points, self.tool_tip = p, t
        self.stamp = float(self.stamp)
        self.wall_offset = float(self.wall_offset)

    @property
    def n_points(self) -> int:
        """Number of points N."""
        return int(self.points.shape[0])


class LiveScene:
    """The newest frames of a stream: what an interpolator may read.

    Parameters
    ----------
    wall : Wall
        The breathing wall the cameras ride on.
    d_m : float
        The scene size D_M (mm): the unit steps are ``d_m / 100`` and the W score is
        normalised by it. Live, it cannot be the bounding box of every frame; the
        planner takes the first frame's unless told.
    keep : int
        How many of the newest frames are kept.
    name : str
        Name recorded in runs.

    Examples
    --------
    >>> live = LiveScene(Wall(), 100.0)
    >>> live.push(LiveFrame(np.eye(3), [0.0, 0, 5], 0.0, normals=np.eye(3)))
    0
    >>> view = live.view(0)
    >>> view.points[0].shape
    (3, 3)
    >>> view.points[1]
    Traceback (most recent call last):
    ...
    coverage_opt.errors.FutureFrameError: frame 1 (stream frame 1) has not arrived yet: the current is stream frame 0
    """

    def __init__(self, wall: Wall, d_m: float, keep: int = KEEP_FRAMES, name: str = "live"):
        self.wall = wall
        self.d_m = float(d_m)
        self.keep = max(1, int(keep))
        self.name = name
        self.metadata: dict[str, Any] = {"source": "live stream"}
        #: Index of the newest frame (-1 before the first).
        self.latest = -1
        self._frames: dict[int, LiveFrame] = {}
        #: Every frame's wall offset so far (the plan-following interpolators read it
        #: through :class:`~coverage_opt.interpolation.core.MoveChecker`).
        self.offsets: list[float] = []

    def push(self, frame: LiveFrame) -> int:
        """Add the next frame (its normals already set); return its stream index.

        Parameters
        ----------
        frame : LiveFrame
            The frame, with normals.

        Returns
        -------
        int
            Its index in the stream (0 for the first).
        """
        self.latest += 1
        self._frames[self.latest] = frame
        self.offsets.append(frame.wall_offset)
        old = self.latest - self.keep
        self._frames.pop(old, None)
        return self.latest

    def get(self, t: int, *, fill: bool = False, local: int | None = None,
            now: int | None = None) -> LiveFrame:
        """The frame of stream index ``t``.

        Parameters
        ----------
        t : int
            Stream index.
        fill : bool
            Answer a frame after ``now`` (not arrived yet) with frame ``now``.
        local : int, optional
            The index the reader used (for the message).
        now : int, optional
            The reader's current frame (default: the newest): frames after it count
            as not arrived, even when they have (a decision that runs late).

        Returns
        -------
        LiveFrame

        Raises
        ------
        FutureFrameError
            ``t`` is after ``now`` and ``fill`` is off.
        ExpiredFrameError
            ``t`` is no longer kept.
        """
        cur = self.latest if now is None else min(int(now), self.latest)
        if t > cur:
            if fill and cur >= 0:
                t = cur
            else:
                name = f"frame {t if local is None else local} (stream frame {t})"
                raise FutureFrameError(f"{name} has not arrived yet: the current is stream "
                                       f"frame {cur}")
        fr = self._frames.get(t)
        if fr is None:
            raise ExpiredFrameError(f"stream frame {t} is no longer kept (the newest "
                                    f"{self.keep} are)")
        return fr

    def view(self, base: int, *, fill: bool = False) -> SceneView:
        """The scene an interpolator reset on stream frame ``base`` reads.

        Parameters
        ----------
        base : int
            The stream frame that is the view's frame 0.
        fill : bool
            Causal mode: frames not arrived yet read as the newest.

        Returns
        -------
        SceneView
        """
        return SceneView(self, base, fill)


class _Series:
    """One per-frame field of a :class:`SceneView`, indexed by the view's frames."""

    def __init__(self, view: SceneView, key: str):
        self._view, self._key = view, key

    def __getitem__(self, t: int) -> Any:
        fr = self._view._frame(int(t))
        return getattr(fr, self._key)

    def __len__(self) -> int:
        return self._view.n_frames


class SceneView:
    """A :class:`LiveScene` as an interpolator sees it: frames numbered from the frame
    it was reset on; ``points``, ``normals``, ``tool_tip`` and ``wall_offset`` indexed
    by frame, ``frame(t)``, ``wall``, ``d_m``, ``n_points`` (of the newest frame).

    Parameters
    ----------
    live : LiveScene
        The frames.
    base : int
        The stream frame that is frame 0 here.
    fill : bool
        Causal mode: a frame not arrived yet (or no longer kept) reads as the newest.
    """

    def __init__(self, live: LiveScene, base: int, fill: bool = False):
        self.live = live
        self.base = int(base)
        self.fill = bool(fill)
        self.wall = live.wall
        self.d_m = live.d_m
        self.name = live.name
        self.metadata = live.metadata
        self.points = _Series(self, "points")
        self.normals = _Series(self, "normals")
        self.tool_tip = _Series(self, "tool_tip")
        self.wall_offset = _Series(self, "wall_offset")
        self.live_offsets = _Series(self, "wall_offset")
        #: The reader's current stream frame (None: the newest); the planner sets it
        #: before each decision, so a decision that runs late still sees no later frame.
        self.now: int | None = None

    def _frame(self, t: int) -> LiveFrame:
        return self.live.get(self.base + t, fill=self.fill, local=t, now=self.now)

    @property
    def n_frames(self) -> int:
        """Frames arrived since the view's frame 0 (the current one included)."""
        return max(self.live.latest - self.base + 1, 1)

    @property
    def n_points(self) -> int:
        """Points of the newest frame."""
        return self.live.get(self.live.latest).n_points

    def check_frame(self, t: int) -> int:
        """``t`` when that frame may be read (:meth:`LiveScene.get` raises otherwise).

        Parameters
        ----------
        t : int
            A frame of the view.

        Returns
        -------
        int
            ``t``.
        """
        self._frame(int(t))
        return int(t)

    def frame(self, t: int) -> dict[str, np.ndarray]:
        """Arrays of frame ``t`` (as :meth:`problems.scenes.Scene.frame`).

        Parameters
        ----------
        t : int
            A frame of the view.

        Returns
        -------
        dict
            ``points``, ``normals``, ``tool_tip``, ``tool_velocity`` (zero: a stream
            does not give it), ``tool_rotation`` (zero) and ``wall_offset``.
        """
        fr = self._frame(int(t))
        return {"points": fr.points, "normals": fr.normals, "tool_tip": fr.tool_tip,
                "tool_velocity": np.zeros(3), "tool_rotation": np.zeros(2),
                "wall_offset": np.float64(fr.wall_offset)}
