"""Moving the cameras from start to goal poses, one step a frame.

Interpolators are found through the entry-point group ``coverage_opt.interpolators``
(:func:`make_interpolator`, :func:`interpolator_names`); :func:`run_interpolation`
runs one over a scene and returns the ``coverage-opt/run@1`` object.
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
