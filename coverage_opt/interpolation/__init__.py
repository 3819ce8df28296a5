"""Moving the cameras from start to goal poses, one step a frame.

Interpolators are found through the entry-point group ``coverage_opt.interpolators``
(:func:`make_interpolator`, :func:`interpolator_names`); :func:`run_interpolation`
runs one over a scene and returns the ``coverage-opt/run@1`` object. Every
interpolator is a policy over one stepping core (:mod:`~coverage_opt.interpolation.core`,
shared with the RL environment) and passes
:func:`~coverage_opt.interpolation.testing.check_interpolator`.

Modules: ``moves`` (actions, steps, goal distances), ``core`` (legality and the
step), ``base`` (the protocol and the run loop), ``fastscore`` (the per-frame scorer),
``plans`` (straight-line plans, :class:`~coverage_opt.interpolation.plans.PlanFollower`),
``baselines`` (``st``, ``sd``, ``sv``), ``receding`` (``rh``), ``graph``,
``registry`` and ``testing`` (the contract).
"""

from coverage_opt.interpolation.base import (
    InterpolationContext,
    Interpolator,
    Steps,
    apply_action,
    at_goal,
    legal_mask,
    pose_error,
    run_interpolation,
    steps_to_goal,
)
from coverage_opt.interpolation.registry import (
    interpolator_info,
    interpolator_names,
    make_interpolator,
)

__all__ = ["InterpolationContext", "Interpolator", "Steps", "apply_action", "at_goal",
           "legal_mask", "pose_error", "run_interpolation", "steps_to_goal",
           "interpolator_info", "interpolator_names", "make_interpolator"]
