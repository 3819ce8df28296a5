"""The ``rl`` interpolator: a trained double DQN policy, evaluated with numpy only.

At every frame it builds the state of eq. 21, masks the actions that are illegal or
would leave too few frames to reach every goal (:func:`coverage_opt.rl.policy.action_mask`),
and takes the allowed action of highest Q-value; the policy's no-op becomes -1 (no
action). Once every camera is at its goal it stays there.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from coverage_opt.errors import InvalidParameterError
from coverage_opt.interpolation.base import InterpolationContext, Interpolator, at_goal
from coverage_opt.rl.policy import (
    RESERVE,
    MaskTracker,
    Policy,
    build_observation,
    default_policy_path,
    load_policy,
)

__all__ = ["RLInterpolator"]


class RLInterpolator(Interpolator):
    """Interpolate with a trained policy.

    Parameters
    ----------
    policy : Policy, str, Path or None
        A policy, or the path of a policy ``.npz``; None: the policy shipped for the
        default scenario (``coverage_opt/data/rl_policy.npz``). The action mask keeps
        back the reserve the policy was trained with (``meta["reserve"]``).

    Examples
    --------
    >>> from problems.scene import make_scene
    >>> from problems.table1 import initial_poses, goal_poses
    >>> from coverage_opt.interpolation.base import run_interpolation
    >>> run = run_interpolation(RLInterpolator(), make_scene(frames=20, points=200),
    ...                         initial_poses(), goal_poses())
    >>> run["method"], len(run["actions"])
    ('rl', 20)
    """

    name = "rl"
    description = "a trained double-DQN policy (numpy inference; the shipped policy by default)"
    free_moves = True

    def __init__(self, policy: Policy | str | Path | None = None):
        if policy is None:
            policy = default_policy_path()
        self.policy = policy if isinstance(policy, Policy) else load_policy(policy)
        # the mask the policy was trained with
        self.reserve = int(self.policy.meta.get("reserve", RESERVE))

    @classmethod
    def available(cls) -> tuple[bool, str]:
        # inference needs numpy only; torch and gymnasium are for training
        return True, ""

    def reset(self, ctx: InterpolationContext, seed=None) -> None:
        super().reset(ctx, seed)
        n_c = np.asarray(ctx.start).shape[0]
        if n_c != self.policy.n_cameras:
            raise InvalidParameterError(f"the policy was trained for {self.policy.n_cameras} "
                                        f"cameras, the poses have {n_c}")
        self._goal = np.asarray(ctx.goal, dtype=float)
        self._noop = self.policy.n_actions - 1 if self.policy.noop else None
        self._tracker = MaskTracker(n_c, noop=self.policy.noop, reserve=self.reserve)

    def act(self, frame: int, poses: np.ndarray) -> int:
        ctx = self.ctx
        if np.all(at_goal(poses, self._goal, ctx.steps)):
            return -1
        scene = ctx.scene
        mask = self._tracker.mask(poses, self._goal, ctx.steps, ctx.n_frames - frame,
                                  wall=scene.wall, offset=float(scene.wall_offset[frame]),
                                  d_col=ctx.camera.d_col)
        obs = build_observation(poses, self._goal, scene, frame)
        action = self.policy.act(obs, mask)
        self._tracker.update(action)
        return -1 if action == self._noop else action
