"""``replan``: exact re-planning every ``period`` frames (beyond the paper).

Every ``period`` frames the goal is solved again, exactly, on the current frame's
cloud, as the goal-pose iteration of :mod:`coverage_opt.goal` does it: the instance
of that frame built at the current poses, with each camera's candidate next poses
(collisions with the other cameras' current positions avoided, as the goal
iteration builds them), is solved by an exact solver (``bnb`` by default), and
cameras whose chosen moves collide with each other go back to stay, as in the goal
iteration. With ``iterations > 1`` the iteration goes on from the poses chosen for
up to that many solve-and-move rounds, so the current goal lies further away. The
candidate lattice is the interpolation's own (``d_M / 100`` and ``pi / 100``) unless
``step`` says otherwise, so with one round each candidate is exactly one action.

Between re-plans, every frame takes one action (one camera, one lattice step)
toward the current goal: among the legal steps toward it, the one of best eq. 3
(binary semantics) on that frame, ties to the larger soft coverage, then to the
lower action index. A step is allowed only while the steps still needed to reach
the *final* goal (the solved goal poses of the context) fit in the frames left,
less ``margin`` frames kept for detours, as in ``rh``; once they no longer do, the
cameras head for the final goal (best step toward it by eq. 3), and when every
step toward it is blocked by another camera, ``sv`` takes over from the poses
reached (it can sidestep), so the run ends at the final goal within the horizon.
When the current goal is reached before the next re-plan, or no step toward it is
legal, the free move of best eq. 3 is taken if it beats staying (when a re-plan
chose stay for every camera, none does: the solve compared every single move with
stay), else the cameras stay.

The run is deterministic: the solver is called with the seed given at reset, and
every choice breaks ties by a fixed order.
"""

from __future__ import annotations

import time

import numpy as np

from coverage_opt import tolerance
from coverage_opt.errors import CoverageOptError, InvalidParameterError
from coverage_opt.goal.local import resolve_collisions
from coverage_opt.interpolation.base import (
    N_MOVES,
    InterpolationContext,
    Interpolator,
    action_poses,
    legal_mask,
    steps_to_goal,
)
from coverage_opt.validation import check_int, check_number

__all__ = ["Replan", "DEFAULT_PERIOD"]

#: Re-plan every third frame: on the validation scenarios (scene seed 100, both
#: families; ``examples/bench_replan.py``) the build and exact solve (``bnb``) of a
#: re-plan took a median of 19 ms but up to 85 ms of CPU time (one thread), more than
#: one 30 Hz frame period (33.3 ms) and within three (100 ms), where the solve is
#: spread over the frames until the next one. Where the worst re-plan fits in one
#: frame period, ``period=1``.
DEFAULT_PERIOD = 3
FRAME_PERIOD_S = 1.0 / 30.0  # the cameras' frame rate


class Replan(Interpolator):
    """Exact re-planning: solve the goal again every ``period`` frames on the current
    frame and step toward it, keeping the final goal reachable.

    Parameters
    ----------
    period : int
        Frames between two solves (the ``k`` of "every k frames"), >= 1.
    solver : str or Solver
        Exact solver, a registry name (``bnb``, ``milp-highs``, ``cpsat``,
        ``exhaustive``) or a solver object whose ``exact`` is true.
    iterations : int
        Solve-and-move rounds of the goal iteration per re-plan (>= 1).
    margin : int
        Frames kept in reserve beyond the steps still needed to reach the final goal.
    step, rot_step : float, optional
        Candidate lattice of the re-plan instances (mm, rad); default: the
        interpolation's steps, so a candidate is one action.
    time_limit : float, optional
        Seconds per solve (None: none; the answer is then always optimal).

    Attributes
    ----------
    replans : list of int
        After a run, the frames on which the goal was solved again.
    solve_times_s : list of float
        Build and solve time of each re-plan.

    Examples
    --------
    >>> from problems import make_scene
    >>> from problems.table1 import goal_poses, initial_poses
    >>> from coverage_opt.interpolation.base import run_interpolation
    >>> interp = Replan(period=3)
    >>> run = run_interpolation(interp, make_scene(frames=9, points=150), initial_poses(),
    ...                         initial_poses())
    >>> interp.replans, run["summary"]["illegal_actions"]
    ([0, 3, 6], 0)
    """

    name = "replan"
    causal = True  # reads the current frame only
    description = ("exact re-planning: re-solve the goal on the current frame every k frames "
                   "and step toward it, keeping the final goal reachable")
    free_moves = True

    def __init__(self, period: int = DEFAULT_PERIOD, solver="bnb", iterations: int = 1,
                 margin: int = 8, step: float | None = None, rot_step: float | None = None,
                 time_limit: float | None = None):
        from solvers.base import Solver
        from solvers.registry import make_solver

        self.period = check_int(period, "period", min=1)
        self.iterations = check_int(iterations, "iterations", min=1)
        self.margin = check_int(margin, "margin", min=0)
        self.step = check_number(step, "step", min=0, min_open=True, allow_none=True)
        self.rot_step = check_number(rot_step, "rot_step", min=0, min_open=True,
                                     allow_none=True)
        self.time_limit = check_number(time_limit, "time_limit", min=0, min_open=True,
                                       allow_none=True)
        if isinstance(solver, Solver):
            slv = solver
        elif isinstance(solver, str):
            try:
                slv = make_solver(solver)
            except CoverageOptError as exc:  # unknown or unavailable: one clear line
                raise InvalidParameterError(f"replan: {exc}") from None
        else:
            raise InvalidParameterError(f"solver must be a solver name or a Solver, got "
                                        f"{type(solver).__name__}")
        if not slv.exact:
            raise InvalidParameterError(
                f"replan needs an exact solver (bnb, milp-highs, cpsat, exhaustive); "
                f"{slv.name!r} is not exact")
        self.solver = slv
        self.replans: list[int] = []
        self.solve_times_s: list[float] = []

    def reset(self, ctx: InterpolationContext, seed=None) -> None:
        """Set the re-plan instances' configuration and clear the record of a run.

        The current goal starts at the start poses, until the first re-plan.

        Parameters
        ----------
        ctx : InterpolationContext
            The run's scene, start and goal poses, steps, camera and frames.
        seed : int, optional
            Passed to every solve.
        """
        from dataclasses import replace

        from problems.instances import InstanceConfig

        super().reset(ctx, seed)
        self.seed = seed
        n_c = np.asarray(ctx.start).shape[0]
        # the goal iteration's instances (coverage_opt.goal): collisions avoided, on the
        # interpolation's step lattice unless told otherwise
        base = InstanceConfig(camera=ctx.camera, eps=ctx.eps)
        self.config = replace(
            base, avoid_collisions=True,
            step=ctx.steps.trans if self.step is None else self.step,
            rot_step=ctx.steps.rot if self.rot_step is None else self.rot_step)
        # move m of the action order (+x, -x, +y, -y, +QX, -QX, +QY, -QY): free coordinate
        # m // 2 over (x, y, Q_X, Q_Y), sign + for even m
        self._dof = np.tile(np.arange(N_MOVES) // 2, n_c)
        self._sign = np.tile(np.where(np.arange(N_MOVES) % 2 == 0, 1, -1), n_c)
        self._cam = np.repeat(np.arange(n_c), N_MOVES)
        self._action_lattice = self.step is None and self.rot_step is None
        self.goal_now = np.asarray(ctx.start, dtype=float).copy()
        self.replans = []
        self.solve_times_s = []
        self._endgame = None

    # -- re-planning ------------------------------------------------------------

    def _instance(self, frame, poses):
        from problems.instances import build_instance

        return build_instance(self.ctx.scene, frame, poses, config=self.config)

    def _solve_round(self, inst):
        """The chosen poses of one solve-and-move round (the current poses when the
        solver has no feasible selection)."""
        from coverage_opt.model import evaluate

        cand = np.asarray(inst.metadata["candidates"], dtype=float)
        n_c = cand.shape[0]
        stay = np.zeros(n_c, dtype=np.int64)
        sel = stay
        if inst.is_feasible:
            sol = self.solver.solve(inst, time_limit=self.time_limit, seed=self.seed)
            if sol.selection is not None:
                sel = resolve_collisions(cand[:, 0], cand, sol.selection,
                                         self.ctx.camera.d_col)
                if not evaluate(inst, sel).feasible:
                    sel = stay
        return cand[np.arange(n_c), sel]

    def _replan(self, frame, poses, inst):
        goal = self._solve_round(inst)
        dof = [0, 1, 3, 4]
        for _ in range(self.iterations - 1):
            if np.allclose(goal[:, dof], poses[:, dof]):
                break
            nxt = self._solve_round(self._instance(frame, goal))
            if np.allclose(nxt[:, dof], goal[:, dof]):
                break
            poses, goal = goal, nxt
        self.goal_now = goal
        self.replans.append(int(frame))

    # -- one action per frame ---------------------------------------------------

    def _scores(self, inst, frame, poses, acts):
        """Eq. 3 (binary) and soft coverage after each action in ``acts`` (one camera,
        one step), from the instance at the current poses when its candidates are the
        actions, else from an instance built at the moved poses."""
        from coverage_opt.model import point_values

        a = np.asarray(inst.coverage)
        w = np.asarray(inst.weights)
        base = a[:, 0, :].sum(axis=0)
        if self._action_lattice:
            cam, move = np.divmod(acts, N_MOVES)
            rows = a[cam, move + 1, :]
        else:
            from coverage_opt.scoring import coverage_tensor

            sc = self.ctx.scene
            new, _ = action_poses(poses, self.ctx.steps, sc.wall, float(sc.wall_offset[frame]))
            cam = acts // N_MOVES
            fr = sc.frame(frame)
            rows = coverage_tensor(new[acts][:, None, :], fr["points"], fr["normals"],
                                   self.ctx.camera)[:, 0, :]
            np.clip(rows, 0.0, 1.0, out=rows)
        sums = base[None, :] - a[cam, 0, :] + rows
        return point_values(inst, sums) @ w, sums @ w

    @staticmethod
    def _stay_values(inst):
        from coverage_opt.model import point_values

        return point_values(inst, np.asarray(inst.coverage)[:, 0, :].sum(axis=0))

    def _toward(self, poses, goal):
        r = steps_to_goal(poses, goal, self.ctx.steps)[self._cam, self._dof]
        return (r != 0) & (np.sign(r) == self._sign)

    def _best(self, inst, frame, poses, mask):
        acts = np.flatnonzero(mask)
        binary, soft = self._scores(inst, frame, poses, acts)
        order = np.lexsort((acts, -soft, -binary))
        return int(acts[order[0]])

    def _finish(self, frame, poses):
        """``sv`` from the poses reached to the final goal (it sidesteps blockers)."""
        from coverage_opt.interpolation.registry import make_interpolator

        if self._endgame is None:
            ctx = self.ctx
            self._endgame = make_interpolator("sv")
            self._endgame.reset(InterpolationContext(ctx.scene, np.array(poses, dtype=float),
                                                     ctx.goal, ctx.steps, ctx.camera,
                                                     ctx.n_frames, ctx.eps))
        return int(self._endgame.act(frame, poses))

    def act(self, frame, poses):
        """Re-plan on every ``period``-th frame, then the step of best eq. 3 toward the
        current goal while the final goal stays reachable (see the module notes).

        Parameters
        ----------
        frame : int
            Index of the current frame.
        poses : ndarray (N_C, 5)
            The poses before the action, z on the frame's wall.

        Returns
        -------
        int
            ``camera * 8 + move``, or -1 for no action.
        """
        ctx = self.ctx
        if self._endgame is not None:
            return self._finish(frame, poses)
        poses = np.asarray(poses, dtype=float)
        sc = ctx.scene
        off = float(sc.wall_offset[frame])
        left = ctx.n_frames - frame - 1  # frames after this one
        need = int(np.abs(steps_to_goal(poses, ctx.goal, ctx.steps)).sum())
        legal = legal_mask(poses, ctx.steps, sc.wall, off, ctx.camera.d_col)
        to_final = self._toward(poses, ctx.goal)
        free = legal & (need + np.where(to_final, -1, 1) <= left - self.margin)
        stay_ok = need == 0 or need <= left - self.margin
        inst = None
        if free.any() or stay_ok:
            t0 = time.perf_counter()
            inst = self._instance(frame, poses)
            if frame % self.period == 0:
                self._replan(frame, poses, inst)
                self.solve_times_s.append(time.perf_counter() - t0)
            ok = free & self._toward(poses, self.goal_now)
            if ok.any():
                return self._best(inst, frame, poses, ok)
            if free.any():
                # at the current goal before the next re-plan (or blocked): the free move
                # of best eq. 3, when it beats staying
                a = self._best(inst, frame, poses, free)
                if (not stay_ok or self._scores(inst, frame, poses, np.array([a]))[0][0]
                        > float(np.asarray(inst.weights) @ self._stay_values(inst))
                        + tolerance.tie_tol(inst)):
                    return a
            if stay_ok:
                return -1
        # the reserve is reached: only steps toward the final goal; sv when all are blocked
        ok = legal & to_final
        if not ok.any():
            return self._finish(frame, poses)
        return self._best(inst if inst is not None else self._instance(frame, poses),
                          frame, poses, ok)
