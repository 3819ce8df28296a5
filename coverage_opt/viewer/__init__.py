"""An interactive 3-D viewer of interpolation runs: one self-contained HTML page.

The page shows, on the frames of a run, the tissue cloud coloured by how many cameras
see each point (reconstructable points, ``sum_i A[i, j] >= 2``, drawn large and
opaque, the others small and faint), the wall (the sphere patch over the cameras'
bounds, breathing with the frame), every camera's view cone, the tool tip and the
goal poses; a frame slider with a play button; the VR and reconstructed-points curves
of every run with a marker at the current frame; and a drop-down that switches
between runs. plotly's JavaScript is inlined, so the page makes no network request.

Only :mod:`coverage_opt.viewer.page` imports plotly (the ``[plot]`` extra). Everything the page draws is
computed here, in numpy; the page's script only swaps arrays when the frame or the
run changes. To keep the page small, the slider visits every k-th frame (at most
``max_frames`` of them, the last frame always included) and at most ``max_points``
points of the cloud are drawn; the counts and the reconstructable flags are computed
on the whole cloud.

The modules: :mod:`~coverage_opt.viewer.data` (what is drawn),
:mod:`~coverage_opt.viewer.page` (the page) and :mod:`~coverage_opt.viewer.assets`
(its template and script).
"""

from coverage_opt.viewer.data import (
    MAX_FRAMES,
    MAX_POINTS,
    GoalView,
    RunView,
    cone_vertices,
    point_terms,
    sample_frames,
    view_data,
)
from coverage_opt.viewer.page import render_html, write_view

__all__ = ["RunView", "GoalView", "sample_frames", "point_terms", "cone_vertices",
           "view_data", "render_html", "write_view", "MAX_FRAMES", "MAX_POINTS"]
