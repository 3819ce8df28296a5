"""Reinforcement-learning viewpoint interpolation (the ``rl`` interpolator).

- numpy only: :mod:`coverage_opt.rl.observation` (the state, eq. 21),
  :mod:`coverage_opt.rl.mask` (the action mask and the ``sv`` endgame),
  :mod:`coverage_opt.rl.policy` (a trained policy's inference and file format),
  :mod:`coverage_opt.rl.features` (per-action features),
  :mod:`coverage_opt.rl.interpolator` (:class:`RLInterpolator`),
  :mod:`coverage_opt.rl.poses` (random start and goal pairs),
  :mod:`coverage_opt.rl.scenarios` and :mod:`coverage_opt.rl.evaluation`.
- needs gymnasium: :mod:`coverage_opt.rl.env`, the environment
  ``coverage_opt/ViewpointInterp-v0`` (it steps through the interpolators' core,
  :class:`coverage_opt.interpolation.core.Stepper`), and :mod:`coverage_opt.rl.wrappers`.
- needs torch: :mod:`coverage_opt.rl.dqn` (the double DQN trainer),
  :mod:`coverage_opt.rl.networks` (Q-network, replay, targets),
  :mod:`coverage_opt.rl.imitation` (behaviour cloning) and :mod:`coverage_opt.rl.training`.

Importing this package imports neither torch nor gymnasium; they come with the
optional extra ``coverage-opt[rl]`` and are needed only to train.
"""

__all__ = ["policy", "interpolator", "env", "dqn"]
