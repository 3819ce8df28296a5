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
- ``.pcd`` (PCL, Open3D): ``DATA ascii``, ``DATA binary`` or ``DATA
  binary_compressed`` (PCL's compressed save, Open3D's ``compressed=True``: after the
  header, the compressed and the decompressed size as little-endian uint32, then the
  LZF-compressed points field by field, all ``x``, then all ``y``, ...; both sizes
  are checked against the header and the file, see :mod:`~problems.formats.lzf`),
  fields ``x y z`` and optionally ``normal_x normal_y normal_z`` (or ``nx ny nz``),
  any other fields (``rgb``, ``intensity``, ``curvature``, ...) skipped; ``POINTS``
  must equal ``WIDTH * HEIGHT`` and the body must hold exactly that many points (an
  organised cloud, ``HEIGHT`` > 1, is read row by row; its NaN points are dropped,
  see below). The ``VIEWPOINT`` is not applied: the points are taken as they are
  stored.
- ``.csv`` and ``.txt``: comma-, semicolon- or whitespace-separated, ``#`` comment
  lines and blank lines ignored. With a header naming ``x``, ``y``, ``z`` (and
  optionally ``nx``, ``ny``, ``nz``) those columns are used and the others ignored;
  otherwise there must be 3 columns (x, y, z) or 6 (x, y, z, nx, ny, nz).
- ``.xyz``: rows of at least 3 numbers, x y z first (further columns, e.g. colours,
  skipped); no header. ``.xyzn``: rows of exactly 6 numbers, x y z nx ny nz.
  ``.xyzrgb`` (Open3D's): rows of exactly 6 numbers, x y z r g b; the colours are
  skipped.
- ``.pts``: an optional first line holding the point count (checked against the
  body), then rows of at least 3 numbers, x y z first (intensity, colours skipped).
- ``.obj``: the ``v x y z`` vertex lines (a fourth ``w`` or colour values skipped);
  every other line (faces, texture coordinates, ``vn`` normals, which OBJ ties to
  faces rather than vertices) is ignored, so normals are estimated. This reader is
  kept rather than trimesh's: it needs no extra, names the line of an error, and
  reads the vertex-only OBJ files scanners write.
- ``.stl`` (ASCII and binary) and ``.off``: triangle meshes, read with trimesh (the
  optional extra ``formats``: ``pip install 'coverage-opt[formats]'``; without it
  reading a mesh is a one-line error saying so). The points are the mesh's
  vertices, exact duplicates merged (STL stores each triangle's corners on their
  own), in the order of their first appearance; the normals are trimesh's vertex
  normals: the unit normals of the faces around the vertex weighted by the face's
  angle at the vertex, so they point the way the faces are wound (outward for a
  mesh whose faces are counter-clockwise seen from outside). A mesh without faces,
  or with a vertex that no face uses, gives its vertices only, and the normals are
  estimated as for any cloud without normals.

Numbers must be plain decimal numbers (``1.5``, ``-2e3``, ``nan`` and ``inf`` are
recognised): ``1_000``, ``0x10`` or ``1,5`` are not numbers. NaN and infinite
points: a point with a NaN or infinite coordinate, or a NaN or infinite normal
component, is dropped (the holes of an organised PCL cloud, the pixels without depth
of Open3D's ``create_from_depth_image(..., project_valid_depth_only=False)``), and
:func:`read_cloud` / :func:`load_cloud` tell ``report`` how many
(:class:`DroppedPoints`; the command line prints ``FILE: dropped N of M points with
NaN or infinite coordinates`` on stderr); with ``strict=True`` (``--strict``) such a
point is an error instead. A cloud needs at least :data:`MIN_POINTS` = 3 (finite)
points, so a file with no finite point is an error, and coordinates of magnitude at
most :data:`MAX_COORDINATE`. Given normals are scaled to unit length but keep their
direction; a zero-length given normal is an error. Every problem with a file raises
:class:`coverage_opt.errors.InvalidFileError` with a one-line message naming the
file.

Units: the coordinates are in the file's units; :func:`load_cloud` converts them to
millimetres (``units="m"`` multiplies by 1000) and :func:`resolve_units` checks that
the cloud's extent is consistent with the camera model.

The modules: :mod:`~problems.formats.reader` (:func:`load_cloud`, :func:`read_cloud`,
:func:`resolve_units`), :mod:`~problems.formats.checks` (the checks every reader
shares), and one module per family of formats: :mod:`~problems.formats.text`,
:mod:`~problems.formats.arrays`, :mod:`~problems.formats.ply`,
:mod:`~problems.formats.pcd` (with :mod:`~problems.formats.lzf`, the decoder of its
compressed body), :mod:`~problems.formats.mesh`; the files of a recorded sequence:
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
