"""Point-cloud file formats: one reader per extension, strict about what a file says.

Formats (chosen by the file's extension, case-insensitive):

- ``.npz``: an array ``points`` (N, 3) and optionally ``normals`` (N, 3). A scene file
  (``points`` of shape (F, N, 3)) is refused: load it with ``--scene`` /
  :func:`problems.scenes.load_scene` instead.
- ``.npy``: one array (N, 3) of x, y, z, or (N, 6) of x, y, z, nx, ny, nz.
- ``.ply`` (read with plyfile): ASCII, ``binary_little_endian`` or
  ``binary_big_endian``. The ``vertex`` element must have scalar properties ``x``,
  ``y``, ``z``; ``nx``, ``ny``, ``nz`` (or ``normal_x``, ``normal_y``, ``normal_z``)
  are read when present. Other vertex properties and other elements (faces, edges) are
  skipped, whatever their order in the file. A body shorter or longer than the
  header's counts is refused.
- ``.pcd`` (PCL, Open3D): ``DATA ascii`` or ``DATA binary``, fields ``x y z`` and
  optionally ``normal_x normal_y normal_z`` (or ``nx ny nz``), any other fields
  (``rgb``, ``intensity``, ``curvature``, ...) skipped; ``POINTS`` must equal ``WIDTH *
  HEIGHT`` and the body must hold exactly that many points. ``DATA binary_compressed``
  is refused (convert it with ``pcl_convert_pcd_ascii_binary`` or Open3D first). The
  ``VIEWPOINT`` is not applied: the points are taken as they are stored.
- ``.csv`` and ``.txt``: comma-, semicolon- or whitespace-separated, ``#`` comment
  lines and blank lines ignored. With a header naming ``x``, ``y``, ``z`` (and
  optionally ``nx``, ``ny``, ``nz``) those columns are used and the others ignored;
  otherwise there must be 3 columns (x, y, z) or 6 (x, y, z, nx, ny, nz).
- ``.xyz``: rows of at least 3 numbers, x y z first (further columns, e.g. colours,
  skipped); no header. ``.xyzn``: rows of exactly 6 numbers, x y z nx ny nz.
- ``.pts``: an optional first line holding the point count (checked against the
  body), then rows of at least 3 numbers, x y z first (intensity, colours skipped).
- ``.obj``: the ``v x y z`` vertex lines (a fourth ``w`` or colour values skipped);
  every other line (faces, texture coordinates, ``vn`` normals, which OBJ ties to
  faces rather than vertices) is ignored, so normals are estimated.

Numbers must be plain decimal numbers (``1.5``, ``-2e3``, ``nan`` and ``inf`` are
recognised and then refused as non-finite): ``1_000``, ``0x10`` or ``1,5`` are not
numbers. A cloud needs at least :data:`MIN_POINTS` = 3 points and coordinates of
magnitude at most :data:`MAX_COORDINATE`. Given normals are scaled to unit length but
keep their direction; a zero-length given normal is an error. Every problem with a
file raises :class:`coverage_opt.errors.InvalidFileError` with a one-line message
naming the file.

Units: the coordinates are in the file's units; :func:`load_cloud` converts them to
millimetres (``units="m"`` multiplies by 1000) and :func:`resolve_units` checks that
the cloud's extent is consistent with the camera model.

The modules: :mod:`~problems.formats.reader` (:func:`load_cloud`, :func:`read_cloud`,
:func:`resolve_units`), :mod:`~problems.formats.checks` (the checks every reader
shares), and one module per family of formats: :mod:`~problems.formats.text`,
:mod:`~problems.formats.arrays`, :mod:`~problems.formats.ply`,
:mod:`~problems.formats.pcd`; the files of a recorded sequence:
:mod:`~problems.formats.sequence` (the frames' files in order) and
:mod:`~problems.formats.tool_track` (the tool track CSV).
"""

from problems.formats.checks import MAX_COORDINATE, MIN_POINTS
from problems.formats.reader import (
    CLOUD_EXTENSIONS,
    UNITS,
    DroppedPoints,
    load_cloud,
    read_cloud,
    resolve_units,
)
from problems.formats.sequence import natural_key, sequence_files
from problems.formats.text import is_number
from problems.formats.tool_track import read_tool_track

__all__ = ["load_cloud", "read_cloud", "resolve_units", "CLOUD_EXTENSIONS", "MIN_POINTS",
           "MAX_COORDINATE", "UNITS", "is_number", "sequence_files", "natural_key",
           "read_tool_track", "DroppedPoints"]
