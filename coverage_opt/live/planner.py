"""The causal planner: one camera command a frame, under a hard deadline, in two rates.

:class:`LivePlanner` is fed one :class:`~coverage_opt.live.frames.LiveFrame` at a
time by :meth:`LivePlanner.step` and answers with a :class:`Command` (one action:
one camera, one unit step, or stay; the poses after it). It never sees a frame
before it arrives: its interpolator reads the frames through a
:class:`~coverage_opt.live.frames.SceneView`, which raises on a frame not arrived
yet; an interpolator that declares that it reads future frames
(:attr:`~coverage_opt.interpolation.base.Interpolator.causal` False) is refused, and
its causal mode (``GraphPlanner(causal=True)``) taken instead when asked.

**Two rates.** The fast loop is :meth:`LivePlanner.step`: the interpolator chooses
the frame's action, in a decision thread, and the planner waits for it until the
deadline (``deadline_s`` after :meth:`~LivePlanner.step` was called, or after the
normal estimate of a frame that came without normals: that is perception, timed
apart as ``prep_s``). A decision that is not ready by then is replaced by the safe
action, stay, and counted as a deadline miss; the late decision is dropped when it
comes, and while it runs the next frames stay too (counted), so no frame ever
waits for it. The slow loop re-solves the goal poses
(:func:`coverage_opt.goal.find_goal_poses`, local or global, on the newest frame,
warm-started from the last goal) in a background worker *process* every
``GoalPolicy.every_s`` seconds of stream time; a new goal is handed over at the next
frame after it is ready (the interpolator is reset from the poses reached, on that
frame), and each frame records the age of the goal it steered to (its stamp less the
stamp of the frame the goal was solved for).

**Legality.** Every action goes through the stepping core's legality rule
(:func:`~coverage_opt.interpolation.core.apply_action`: bounds, the wall's footprint,
the collision distance ``d_col``); an action it refuses becomes stay, and is
counted, so a goal change (or anything else) never makes an illegal move.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import math
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from coverage_opt.errors import InvalidParameterError
from coverage_opt.geometry import CameraModel, Wall
from coverage_opt.interrupts import deferred_signals
from coverage_opt.live.frames import KEEP_FRAMES, ExpiredFrameError, LiveFrame, LiveScene
from coverage_opt.validation import check_choice, check_int, check_number

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from coverage_opt.interpolation.base import Interpolator

__all__ = ["GoalPolicy", "Command", "LivePlanner", "DEFAULT_DEADLINE_S", "DEFAULT_RATE"]

#: The cameras' frame rate (Hz) and the decision deadline that fits in one period.
DEFAULT_RATE = 33.0
DEFAULT_DEADLINE_S = 0.030
_DEFAULT_CAMERA = CameraModel()  # frozen, so sharing it is safe
_WORKER_START_S = 300.0  # how long the goal worker may take to start (s)


@dataclass(frozen=True)
class GoalPolicy:
    """How the slow loop finds goal poses.

    Parameters
    ----------
    method : {"local", "global"}
        :func:`coverage_opt.goal.find_goal_poses`'s method.
    solver : str
        Solver of the goal iteration.
    every_s : float, optional
        Seconds of stream time between two goal solves (a solve starts on the first
        frame this long after the last one started, when none is running); None:
        the start-time goal is kept for the whole run.
    max_iter : int
        Iteration limit of each solve.
    time_limit : float, optional
        Seconds per solve of the iteration.
    initial : {"solve", "start"}
        The goal before the first solve comes back: ``"solve"`` solves the first
        frame's goal before the first decision (start-up, not under the deadline);
        ``"start"`` holds the start poses until the worker's first goal.
    warm_start : bool
        Start each solve from the last goal (else from the current poses).
    process : bool
        Solve in a background worker process (the default); False: in a thread of
        this process (for environments that cannot start processes).
    niceness : int
        How much the worker process lowers its scheduling priority (``os.nice``), so
        that the fast loop goes first on busy cores.

    Examples
    --------
    >>> GoalPolicy(every_s=1.0).every_s
    1.0
    """

    method: str = "local"
    solver: str = "hybrid"
    every_s: float | None = 1.0
    max_iter: int = 50
    time_limit: float | None = None
    initial: str = "solve"
    warm_start: bool = True
    process: bool = True
    niceness: int = 5

    def __post_init__(self) -> None:
        check_choice(self.method, "goal method", ("local", "global"))
        check_choice(self.initial, "goal initial", ("solve", "start"))
        check_number(self.every_s, "goal every_s", min=0, min_open=True, allow_none=True)
        check_int(self.max_iter, "goal max_iter", min=1)
        check_int(self.niceness, "goal niceness", min=0, max=19)
        check_number(self.time_limit, "goal time_limit", min=0, min_open=True, allow_none=True)
        if not isinstance(self.solver, str):
            raise InvalidParameterError(f"goal solver must be a solver name, got "
                                        f"{type(self.solver).__name__}")


@dataclass(frozen=True)
class Command:
    """What :meth:`LivePlanner.step` answers for one frame.

    Attributes
    ----------
    frame : int
        The frame's index in the stream.
    stamp : float
        Its stamp (s).
    action : int
        ``camera * 8 + move``, or -1 for stay.
    poses : ndarray (N_C, 5)
        The poses after the action, z on the frame's wall (mm, rad).
    late : bool
        The decision missed the deadline (or the previous one was still running):
        the action is the safe one, stay.
    refused : bool
        The interpolator's action was illegal and was replaced by stay.
    latency_s : float
        Seconds from the frame being ready (the call of :meth:`~LivePlanner.step`, or
        the end of the normal estimate of a frame without normals) to the command:
        what the deadline bounds.
    goal_age_s : float or None
        The frame's stamp less the stamp of the frame its goal was solved for (None
        while no goal has been solved).
    goal_changed : bool
        A new goal was handed over on this frame.
    prep_s : float
        Seconds spent estimating the frame's normals (0 when it had them).
    """

    frame: int
    stamp: float
    action: int
    poses: np.ndarray
    late: bool
    refused: bool
    latency_s: float
    goal_age_s: float | None
    goal_changed: bool
    prep_s: float = 0.0

    @property
    def camera(self) -> int | None:
        """The camera that moves (None for stay)."""
        return None if self.action < 0 else self.action // 8


@dataclass
class _GoalState:
    poses: np.ndarray
    frame: int | None = None  # stream frame the goal was solved for (None: start poses)
    stamp: float | None = None
    objective: float | None = None


@dataclass
class _Record:
    """What the planner keeps of a run (read by :mod:`coverage_opt.live.replay`)."""

    commands: list[Command] = field(default_factory=list)
    goal_updates: list[dict[str, Any]] = field(default_factory=list)
    startup_s: float = 0.0
    worker_start_s: float = 0.0
    normals_estimated: int = 0
    busy_frames: int = 0
    dropped_points: int = 0


def _make(method: Any, causal_mode: bool, options: dict[str, Any]) -> Interpolator:
    """The interpolator of a live planner: a name (built through the registry, in its
    causal mode when ``causal_mode`` and the class offers one) or an object."""
    from coverage_opt.interpolation.base import Interpolator
    from coverage_opt.interpolation.registry import get_interpolator_class, make_interpolator

    if isinstance(method, Interpolator):
        if options:
            raise InvalidParameterError("options apply only to a method given by name")
        interp = method
    elif isinstance(method, str):
        cls = get_interpolator_class(method)
        opts = dict(options)
        if causal_mode and not getattr(cls, "causal", True):
            import inspect

            if "causal" not in inspect.signature(cls).parameters:
                raise InvalidParameterError(
                    f"interpolation method {method!r} reads future frames and has no "
                    "causal mode")
            opts["causal"] = True
        interp = make_interpolator(method, **opts)
    else:
        raise InvalidParameterError(f"method must be an interpolator name or an Interpolator, "
                                    f"got {type(method).__name__}")
    if not getattr(interp, "causal", True):
        raise InvalidParameterError(
            f"interpolation method {interp.name!r} reads future frames (it is not causal), "
            "which a live planner cannot give it; use its causal mode "
            f"(causal_mode=True, or --causal: {interp.name}(causal=True))")
    return interp


class LivePlanner:
    """A causal planner: fed one frame at a time, one camera command a frame.

    Parameters
    ----------
    camera : CameraModel
        The camera model; its ``d_col`` is the collision distance.
    wall : Wall
        The wall the cameras ride on.
    start : array_like (N_C, 5), optional
        Start poses (default: the Table 1 initial poses); z is put on the first
        frame's wall.
    method : str or Interpolator
        The fast loop's interpolator: a registered name (``"rh"``, ``"st"``, ``"sv"``,
        ``"rl"``, ``"replan"``, ...; built with ``options``) or an object. It must be
        causal (see ``causal_mode``).
    goal : GoalPolicy, optional
        The slow loop (default ``GoalPolicy()``: local goal with hybrid every second).
    deadline_s : float
        The hard deadline of each decision (s), from the call of :meth:`step` (after
        the normal estimate of a frame without normals).
    rate : float
        The stream's nominal frame rate (Hz): it turns ``horizon_s`` into frames.
    horizon_s : float
        The horizon an interpolator is reset with, in seconds of frames (at least the
        steps the goal needs plus a reserve). Short, the cameras head for each new
        goal; long, ``rh`` is free to chase the current frame's eq. 3 (on the built-in
        scene at 33 Hz, 5 s kept the reconstructed points of the offline pipeline and
        raised the mean VR; ``examples/bench_live.py``).
    d_m : float, optional
        The scene size D_M (mm) of the unit steps and the W score; default: the first
        frame's bounding-box diagonal.
    eps : float
        Weight cap distance of W (mm).
    causal_mode : bool
        A method given by name that reads future frames is built in its causal mode
        (the current frame stands for the future) instead of being refused.
    seed : int, optional
        Passed to the interpolator's reset and the goal solves.
    normals_k : int
        Neighbourhood size of the normal estimate of a frame without normals.
    **options
        Keyword arguments of the interpolator's constructor (a method by name).

    Examples
    --------
    >>> from problems import make_scene
    >>> from coverage_opt.live.frames import LiveFrame
    >>> scene = make_scene(frames=3, points=150)
    >>> with LivePlanner(method="st", goal=GoalPolicy(every_s=None, initial="start"),
    ...                  deadline_s=1.0) as planner:
    ...     cmds = [planner.step(LiveFrame(scene.points[t], scene.tool_tip[t], t / 33,
    ...                                    normals=scene.normals[t]))
    ...             for t in range(3)]
    >>> [c.frame for c in cmds], cmds[0].poses.shape
    ([0, 1, 2], (6, 5))
    """

    def __init__(self, camera: CameraModel = _DEFAULT_CAMERA, wall: Wall | None = None,
                 start: ArrayLike | None = None, method: Any = "rh",
                 goal: GoalPolicy | None = None, deadline_s: float = DEFAULT_DEADLINE_S,
                 rate: float = DEFAULT_RATE, horizon_s: float = 5.0,
                 d_m: float | None = None, eps: float = 10.0, causal_mode: bool = False,
                 seed: int | None = None, normals_k: int = 16, **options: Any):
        from problems.table1 import initial_poses

        self.camera = camera
        self.wall = Wall() if wall is None else wall
        self.start = (initial_poses(self.wall) if start is None
                      else np.asarray(start, dtype=float).copy())
        if self.start.ndim != 2 or self.start.shape[1] != 5 or self.start.shape[0] < 2:
            raise InvalidParameterError(f"start poses must have shape (N_C, 5) with N_C >= 2, "
                                        f"got {self.start.shape}")
        self.goal_policy = GoalPolicy() if goal is None else goal
        if not isinstance(self.goal_policy, GoalPolicy):
            raise InvalidParameterError("goal must be a GoalPolicy")
        self.deadline_s = check_number(deadline_s, "deadline_s", min=0, unit=" s")
        self.rate = check_number(rate, "rate", min=0, min_open=True, unit=" Hz")
        self.horizon_s = check_number(horizon_s, "horizon_s", min=0, min_open=True, unit=" s")
        self.d_m = check_number(d_m, "d_m", min=0, min_open=True, allow_none=True)
        self.eps = check_number(eps, "eps", min=0, min_open=True)
        self.seed = seed
        self.normals_k = check_int(normals_k, "normals_k", min=3)
        self.interpolator = _make(method, causal_mode, options)
        self.method = self.interpolator.name
        self.record = _Record()
        self.live: LiveScene | None = None
        self.poses = self.start.copy()
        self._goal: _GoalState = _GoalState(self.start.copy())
        self._steps: Any = None
        self._decider: cf.ThreadPoolExecutor | None = None
        self._pending: cf.Future[int] | None = None
        self._reset_due: Any = None
        self._goal_pool: cf.Executor | None = None
        self._goal_job: cf.Future[dict[str, Any]] | None = None
        self._goal_job_frame: tuple[int, float, float] | None = None
        self._last_submit: float | None = None
        self._closed = False
        self._base = 0
        pol = self.goal_policy
        if pol.every_s is not None or pol.initial == "start":
            self._open_pool()

    # -- context manager ------------------------------------------------------------

    def __enter__(self) -> LivePlanner:
        """The planner itself; :meth:`close` on leaving.

        Returns
        -------
        LivePlanner
            ``self``.
        """
        return self

    def __exit__(self, *exc: object) -> None:
        """Close the planner (:meth:`close`).

        Parameters
        ----------
        *exc : object
            The exception, if any (not suppressed).
        """
        self.close()

    def close(self) -> None:
        """Stop the decision thread and the goal worker (a running solve is dropped)."""
        if self._closed:
            return
        self._closed = True
        if self._goal_job is not None:
            self._goal_job.cancel()
        if self._goal_pool is not None:
            # a running solve is dropped: the worker process is ended and reaped, so
            # nothing outlives the planner (and no semaphore is left to the tracker)
            procs = list(getattr(self._goal_pool, "_processes", {}).values())
            for proc in procs:
                with contextlib.suppress(Exception):
                    proc.terminate()
            with deferred_signals():
                self._goal_pool.shutdown(wait=True, cancel_futures=True)
        if self._decider is not None:
            self._decider.shutdown(wait=True, cancel_futures=True)

    # -- counts ---------------------------------------------------------------------

    @property
    def deadline_misses(self) -> int:
        """Frames whose decision missed the deadline (stay was commanded)."""
        return sum(c.late for c in self.record.commands)

    @property
    def goal(self) -> np.ndarray:
        """The goal poses steered to now (N_C, 5)."""
        return self._goal.poses.copy()

    # -- the start ------------------------------------------------------------------

    def _start(self, first: LiveFrame) -> None:
        from coverage_opt.interpolation.moves import Steps

        t0 = time.perf_counter()
        d_m = self.d_m
        if d_m is None:
            p = first.points
            d_m = float(np.linalg.norm(p.max(axis=0) - p.min(axis=0)))
            if not d_m > 0:
                raise InvalidParameterError("the first frame's points all coincide: pass d_m")
        self.d_m = d_m
        self.live = LiveScene(self.wall, d_m, keep=KEEP_FRAMES)
        self._steps = Steps.for_scene(self.live)
        self.poses = self.wall.place(self.start, first.wall_offset)
        self._decider = cf.ThreadPoolExecutor(max_workers=1, thread_name_prefix="live-decide")
        self.record.startup_s = time.perf_counter() - t0

    def _open_pool(self) -> None:
        if self._goal_pool is not None:
            return
        if self.goal_policy.process:
            import multiprocessing as mp

            from coverage_opt.live.worker import lower_priority, warm_up

            # spawn: a fork of a process with a decision thread is not safe; the
            # worker runs at a lower priority than the fast loop
            self._goal_pool = cf.ProcessPoolExecutor(max_workers=1,
                                                     mp_context=mp.get_context("spawn"),
                                                     initializer=lower_priority,
                                                     initargs=(self.goal_policy.niceness,))
            # started and warmed up (its imports done) before the first frame: a live
            # system starts its worker before the stream does. A signal meanwhile is
            # held until the worker is up (cutting a spawn short leaves the child's
            # traceback and the resource tracker's warnings on stderr), then raised
            t0 = time.perf_counter()
            with deferred_signals():
                self._goal_pool.submit(warm_up).result(timeout=_WORKER_START_S)
            self.record.worker_start_s = time.perf_counter() - t0
        else:
            self._goal_pool = cf.ThreadPoolExecutor(max_workers=1,
                                                    thread_name_prefix="live-goal")

    def _horizon(self, poses: np.ndarray, goal: np.ndarray) -> int:
        from coverage_opt.interpolation.moves import steps_to_goal

        need = int(np.abs(steps_to_goal(poses, goal, self._steps)).sum())
        margin = int(getattr(self.interpolator, "margin", 8))
        return max(int(math.ceil(self.horizon_s * self.rate)), need + 2 * margin + 2)

    def _context(self, base: int, poses: np.ndarray, goal: np.ndarray) -> Any:
        from coverage_opt.interpolation.base import InterpolationContext

        assert self.live is not None
        view = self.live.view(base, fill=False)
        return InterpolationContext(view, poses.copy(), goal.copy(), self._steps, self.camera,
                                    self._horizon(poses, goal), self.eps)

    # -- the slow loop --------------------------------------------------------------

    def _goal_args(self, frame: LiveFrame) -> tuple[tuple[Any, ...], dict[str, Any]]:
        pol = self.goal_policy
        warm = self._goal.poses if pol.warm_start else self.poses
        args = (frame.points, frame.normals, frame.tool_tip, frame.wall_offset, self.wall,
                np.asarray(warm, dtype=float))
        kw = dict(method=pol.method, solver=pol.solver, max_iter=pol.max_iter,
                  time_limit=pol.time_limit, camera=self.camera, eps=self.eps, seed=self.seed)
        return args, kw

    def _solve_now(self, idx: int, frame: LiveFrame) -> None:
        """The start-time goal, solved here before the first decision."""
        from coverage_opt.live.worker import solve_goal

        t0 = time.perf_counter()
        args, kw = self._goal_args(frame)
        out = solve_goal(*args, **kw)
        self._goal = _GoalState(out["poses"], idx, frame.stamp, out["objective"])
        self._last_submit = frame.stamp  # the next solve is due every_s after this one
        self.record.goal_updates.append({
            "frame": idx, "solved_for": idx, "stamp": frame.stamp, "age_s": 0.0,
            "solve_s": float(time.perf_counter() - t0), "objective": out["objective"],
            "start_up": True})

    def _poll_goal(self, idx: int, frame: LiveFrame) -> bool:
        """Hand over a finished goal (True when one was) and start a solve when due."""
        changed = False
        job = self._goal_job
        if job is not None and job.done():
            self._goal_job = None
            assert self._goal_job_frame is not None
            src, stamp, t_sub = self._goal_job_frame
            out = job.result()  # an error in the worker surfaces here
            self._goal = _GoalState(np.asarray(out["poses"], dtype=float), src, stamp,
                                    float(out["objective"]))
            self.record.goal_updates.append({
                "frame": idx, "solved_for": src, "stamp": frame.stamp,
                "age_s": float(frame.stamp - stamp), "solve_s": float(out["solve_s"]),
                "turnaround_s": float(time.perf_counter() - t_sub),
                "objective": float(out["objective"]), "start_up": False})
            changed = True
        pol = self.goal_policy
        due = pol.every_s is not None and (
            self._last_submit is None or frame.stamp - self._last_submit >= pol.every_s)
        if pol.initial == "start" and self._last_submit is None:
            due = True
        if due and self._goal_job is None and self._goal_pool is not None:
            from coverage_opt.live.worker import solve_goal

            args, kw = self._goal_args(frame)
            self._goal_job = self._goal_pool.submit(solve_goal, *args, **kw)
            self._goal_job_frame = (idx, frame.stamp, time.perf_counter())
            self._last_submit = frame.stamp
        return changed

    def wait_for_goal(self, timeout: float | None = None) -> bool:
        """Block until the running goal solve (if any) has finished; it is handed over
        on the next :meth:`step`. For tests and offline replays only: live, the fast
        loop never waits for the slow one.

        Parameters
        ----------
        timeout : float, optional
            Seconds to wait at most.

        Returns
        -------
        bool
            True when no solve is running any more.
        """
        job = self._goal_job
        if job is None:
            return True
        try:
            job.exception(timeout=timeout)
        except cf.TimeoutError:
            return False
        return True

    # -- the fast loop --------------------------------------------------------------

    def _decide_task(self, ctx: Any, idx: int, local: int, poses: np.ndarray) -> int:
        """Runs in the decision thread: the reset a goal change asks for, then act,
        seeing no frame after ``idx`` however late it runs."""
        interp = self.interpolator
        if ctx is not None:
            ctx.scene.now = idx
            interp.reset(ctx, seed=self.seed)
        view: Any = interp.ctx.scene
        view.now = idx
        return int(interp.act(local, poses))

    def _decide(self, idx: int, deadline_at: float) -> tuple[int, bool]:
        """The interpolator's action for stream frame ``idx`` and whether it was late."""
        assert self._decider is not None
        pending = self._pending
        if pending is not None:
            if not pending.done():
                self.record.busy_frames += 1
                return -1, True
            self._pending = None
            try:
                pending.result()  # a late decision is dropped; its error is not ...
            except ExpiredFrameError:
                pass  # ... unless it ran so late that its frame was no longer kept
        ctx, self._reset_due = self._reset_due, None
        base = idx if ctx is not None else self._base
        if ctx is not None:
            self._base = idx
        fut = self._decider.submit(self._decide_task, ctx, idx, idx - base, self.poses.copy())
        try:
            action = fut.result(timeout=max(deadline_at - time.perf_counter(), 0.0))
        except cf.TimeoutError:
            self._pending = fut
            return -1, True
        if time.perf_counter() > deadline_at:
            return -1, True
        return action, False

    def step(self, frame: LiveFrame) -> Command:
        """Take the next frame; return its command, within the deadline.

        Parameters
        ----------
        frame : LiveFrame
            The frame that has just arrived (its stamp after the previous frame's).

        Returns
        -------
        Command
            The action (stay when the decision was late or illegal) and the poses
            after it.

        Raises
        ------
        InvalidParameterError
            After :meth:`close`, for a frame that is no :class:`LiveFrame`, or for a
            stamp that does not increase.
        """
        from coverage_opt.interpolation.core import apply_action
        from problems.normals import estimate_normals

        t_in = time.perf_counter()
        deadline_at = t_in + self.deadline_s
        if self._closed:
            raise InvalidParameterError("the live planner is closed")
        if not isinstance(frame, LiveFrame):
            raise InvalidParameterError(f"step takes a LiveFrame, got {type(frame).__name__}")
        cmds = self.record.commands
        if cmds and not frame.stamp > cmds[-1].stamp:
            raise InvalidParameterError(f"frame stamps must increase: {frame.stamp} after "
                                        f"{cmds[-1].stamp}")
        prep = 0.0
        if frame.normals is None:
            # perception, not decision: a reconstruction usually gives normals; the
            # estimate's time is recorded (prep_s) and the deadline starts after it
            frame.normals = estimate_normals(frame.points, k=min(self.normals_k,
                                                                 frame.n_points))
            self.record.normals_estimated += 1
            t_ready = time.perf_counter()
            prep = t_ready - t_in
            t_in, deadline_at = t_ready, t_ready + self.deadline_s
        self.record.dropped_points += int(frame.dropped)
        changed = False
        if self.live is None:  # the first frame: start-up, not under the deadline
            self._start(frame)
            assert self.live is not None
            idx = self.live.push(frame)
            if self.goal_policy.initial == "solve":
                self._solve_now(idx, frame)
                changed = True
            self._base = idx
            self.interpolator.reset(self._context(idx, self.poses, self._goal.poses),
                                    seed=self.seed)
            self._poll_goal(idx, frame)
            t_in = time.perf_counter()
            deadline_at = t_in + self.deadline_s
        else:
            idx = self.live.push(frame)
            self.poses = self.wall.place(self.poses, frame.wall_offset)
            if self._poll_goal(idx, frame):
                changed = True
                self._reset_due = self._context(idx, self.poses, self._goal.poses)
        action, late = self._decide(idx, deadline_at)
        new, legal = apply_action(self.poses, action, self._steps, self.wall,
                                  frame.wall_offset, self.camera.d_col)
        refused = not legal
        if refused:
            action = -1
        self.poses = new
        g = self._goal
        age = None if g.stamp is None else float(frame.stamp - g.stamp)
        cmd = Command(idx, frame.stamp, int(action), new.copy(), bool(late), refused,
                      time.perf_counter() - t_in, age, changed, prep)
        cmds.append(cmd)
        return cmd
