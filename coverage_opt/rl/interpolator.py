"""The ``rl`` interpolator: a trained double DQN policy, evaluated with numpy only.

At every frame it builds the policy's observation (the state of eq. 21, with the
time to go for ``state="paper-time"`` policies, or the per-action feature rows of
:mod:`coverage_opt.rl.features` for ``kind="action-features"`` policies), masks the
actions that are illegal or would leave too few frames to reach every goal
(:func:`coverage_opt.rl.policy.action_mask`), and takes the allowed action of highest
Q-value; the policy's no-op becomes -1 (no action). Policies with
``stop_at_goal`` (the default) stay once every camera is at its goal; the others go
on choosing (the mask still brings every camera back by the last frame). Once the
reserve of frames is reached, ``sv`` takes over from the current poses
(:class:`coverage_opt.rl.policy.Endgame`), as in ``rh``.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, cast

import numpy as np

from coverage_opt.errors import InvalidParameterError
from coverage_opt.interpolation.base import InterpolationContext, Interpolator, at_goal
from coverage_opt.rl.policy import (
    RESERVE,
    Endgame,
    MaskTracker,
    Policy,
    build_observation,
    default_policy_path,
    load_policy,
)
from coverage_opt.validation import check_int

if TYPE_CHECKING:
    from problems.scenes import Scene

__all__ = ["RLInterpolator", "ENDGAME_RESERVE"]

#: Smallest reserve used at inference. The shipped policy was trained with 12; with 12,
#: one test scenario (deforming-abdomen s202) ended 2 steps short of its goal when
#: float rounding in another environment changed the policy's ties: the endgame's
#: ``sv`` spent the reserve on a sidestep. 20 brings every validation and test
#: scenario home, at -0.2 to -0.6 % of VR on the validation scenarios.
ENDGAME_RESERVE = 20


class RLInterpolator(Interpolator):
    """Interpolate with a trained policy.

    Parameters
    ----------
    policy : Policy, str, Path or None
        A policy, or the path of a policy ``.npz``; None: the policy shipped for the
        default scenario (``coverage_opt/data/rl_policy.npz``).
    reserve : int, optional
        Frames the action mask keeps back for the ``sv`` endgame. None: the larger of
        the reserve the policy was trained with (``meta["reserve"]``) and
        :data:`ENDGAME_RESERVE`.

    Examples
    --------
    >>> from problems.scenes import make_scene
    >>> from problems.table1 import initial_poses, goal_poses
    >>> from coverage_opt.interpolation.base import run_interpolation
    >>> run = run_interpolation(RLInterpolator(), make_scene(frames=20, points=200),
    ...                         initial_poses(), goal_poses())
    >>> run["method"], len(run["actions"])
    ('rl', 20)
    """

    name = "rl"
    causal = True  # reads the current frame only
    description = "a trained double-DQN policy (numpy inference; the shipped policy by default)"
    free_moves = True

    def __init__(self, policy: Policy | str | Path | None = None, reserve: int | None = None):
        if policy is None:
            policy = default_policy_path()
        self.policy = policy if isinstance(policy, Policy) else load_policy(policy)
        if reserve is None:
            reserve = max(int(self.policy.meta.get("reserve", RESERVE)), ENDGAME_RESERVE)
        check_int(reserve, "reserve", min=0)
        self.reserve = int(reserve)

    @classmethod
    def available(cls) -> tuple[bool, str]:
        """Whether the interpolator can run here: always (inference needs numpy only).

        Returns
        -------
        ok : bool
            True: torch and gymnasium are needed for training only.
        why : str
            Empty.
        """
        return True, ""

    def reset(self, ctx: InterpolationContext, seed: int | None = None) -> None:
        """Start a run: check the policy's cameras, set up the mask and the endgame.

        Parameters
        ----------
        ctx : InterpolationContext
            The run's scene, start and goal poses, steps, camera, frames and ``eps``.
        seed : int, optional
            Unused (the policy is deterministic).

        Raises
        ------
        InvalidParameterError
            When the policy was trained for another number of cameras.
        """
        super().reset(ctx, seed)
        n_c = np.asarray(ctx.start).shape[0]
        if n_c != self.policy.n_cameras:
            raise InvalidParameterError(f"the policy was trained for {self.policy.n_cameras} "
                                        f"cameras, the poses have {n_c}")
        self._goal = np.asarray(ctx.goal, dtype=float)
        self._noop = self.policy.n_actions - 1 if self.policy.noop else None
        self._tracker = MaskTracker(n_c, noop=self.policy.noop, reserve=self.reserve)
        self._stop = bool(self.policy.meta.get("stop_at_goal", True))
        self._endgame = Endgame()
        self._feat = None
        if self.policy.kind == "action-features":
            from coverage_opt.rl.features import DEFAULT_STRIDE, ActionFeaturizer

            self._feat = ActionFeaturizer(ctx.scene, ctx.camera, ctx.eps,
                                          int(self.policy.meta.get("stride", DEFAULT_STRIDE)))

    def act(self, frame: int, poses: np.ndarray) -> int:
        """The policy's allowed action of highest Q-value at ``frame`` (-1: none).

        Parameters
        ----------
        frame : int
            Index of the current frame.
        poses : np.ndarray (N_C, 5)
            The poses before the action.

        Returns
        -------
        int
            A move index, or -1 for no action (the no-op, at the goal with
            ``stop_at_goal``, or the endgame's choice).
        """
        ctx = self.ctx
        if self._stop and np.all(at_goal(poses, self._goal, ctx.steps)):
            return -1
        scene = cast("Scene", ctx.scene)
        left = ctx.n_frames - frame
        if self._endgame.active:
            return self._endgame.act(ctx, frame, poses)
        mask = self._tracker.mask(poses, self._goal, ctx.steps, left,
                                  wall=scene.wall, offset=float(scene.wall_offset[frame]),
                                  d_col=ctx.camera.d_col)
        if self._tracker.tight:  # the reserve is reached: sv brings everyone home
            return self._endgame.act(ctx, frame, poses)
        if self._feat is not None:
            obs, _ = self._feat.features(frame, poses, self._goal, ctx.steps, left,
                                         ctx.n_frames)
            if not self.policy.noop:
                obs = obs[:-1]
        elif self.policy.state == "paper-time":
            obs = build_observation(poses, self._goal, scene, frame, left / ctx.n_frames)
        else:
            obs = build_observation(poses, self._goal, scene, frame)
        action = self.policy.act(obs, mask)
        self._tracker.update(action)
        return -1 if action == self._noop else action
