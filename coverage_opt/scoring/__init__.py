"""Visibility V, reconstructability R, weights W, the coverage kernel, candidates,
motion penalty and metrics.

Everything here follows the conventions of the documentation (visibility, motion
penalty, metrics; paper eq. 1 to 7). The package holds four modules, one job each:

- :mod:`coverage_opt.scoring.coverage`: V, R, W, the one coverage kernel
  (:func:`coverage_rows` over a point set's :class:`PointFactors`, used by instance
  building, the interpolators' per-frame scorer, the RL features and the RL env) and
  the per-frame metrics of a run;
- :mod:`coverage_opt.scoring.candidates`: the candidate lattice and candidate poses;
- :mod:`coverage_opt.scoring.motion`: the motion penalty and its parameters;
- :mod:`coverage_opt.scoring.occlusion`: the depth-buffer occlusion test.

Every name is importable from ``coverage_opt.scoring`` itself.
"""

from coverage_opt.geometry import optical_axis  # noqa: F401  (importable here before the split)
from coverage_opt.scoring.candidates import candidate_lattice, candidate_poses, on_footprint
from coverage_opt.scoring.coverage import (
    COVER_TOL,
    PointFactors,
    coverage_matrix,
    coverage_rows,
    coverage_tensor,
    frame_metrics,
    point_factors,
    tool_weights,
    visibility_terms,
)
from coverage_opt.scoring.motion import MotionParams, motion_cost, motion_terms
from coverage_opt.scoring.occlusion import occlusion_mask

__all__ = [
    "MotionParams",
    "visibility_terms",
    "coverage_matrix",
    "coverage_tensor",
    "tool_weights",
    "candidate_lattice",
    "candidate_poses",
    "on_footprint",
    "motion_cost",
    "motion_terms",
    "frame_metrics",
    "occlusion_mask",
    "COVER_TOL",
    "PointFactors",
    "point_factors",
    "coverage_rows",
]
