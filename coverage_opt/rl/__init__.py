"""Reinforcement-learning viewpoint interpolation (the ``rl`` interpolator).

- :mod:`coverage_opt.rl.policy`: numpy only; the state (eq. 21), the action mask and
  a trained policy's inference and file format.
- :mod:`coverage_opt.rl.interpolator`: :class:`RLInterpolator`, numpy only.
- :mod:`coverage_opt.rl.env`: the Gymnasium environment
  ``coverage_opt/ViewpointInterp-v0`` (needs gymnasium).
- :mod:`coverage_opt.rl.dqn`: the double DQN trainer (needs torch).

Importing this package imports neither torch nor gymnasium; they come with the
optional extra ``coverage-opt[rl]`` and are needed only to train.
"""

__all__ = ["policy", "interpolator", "env", "dqn"]
