"""Triangle meshes, read with trimesh: ``.stl`` (ASCII and binary) and ``.off``.

trimesh is an optional dependency (the ``formats`` extra): it is imported when a mesh
is read, and a missing trimesh is a one-line error saying how to install it.
"""

from __future__ import annotations

import os

import numpy as np

from coverage_opt.errors import InvalidFileError
from coverage_opt.tolerance import ZERO_LENGTH
from problems.formats.checks import _one_line

__all__ = ["MESH_EXTENSIONS"]

#: The mesh extensions read with trimesh, and trimesh's name of each file type.
MESH_EXTENSIONS = {".stl": "stl", ".off": "off"}


def _trimesh(path: str | os.PathLike[str], ext: str):
    """The trimesh module, or a one-line error naming the extra that brings it."""
    try:
        import trimesh
    except ImportError:
        raise InvalidFileError(path, f"reading {ext} meshes needs trimesh, which is not "
                                     "installed: pip install 'coverage-opt[formats]'") from None
    return trimesh


def _load_mesh(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray | None]:
    """The vertices of a mesh (exact duplicates merged) and trimesh's vertex normals."""
    ext = os.path.splitext(str(path))[1].lower()
    trimesh = _trimesh(path, ext)
    try:
        mesh = trimesh.load(str(path), file_type=MESH_EXTENSIONS[ext], process=False,
                            force="mesh")
        vertices = np.asarray(mesh.vertices, dtype=float).reshape(-1, 3)
        faces = getattr(mesh, "faces", None)
        faces = np.asarray(np.zeros((0, 3)) if faces is None else faces,
                           dtype=np.int64).reshape(-1, 3)
    except (OSError, MemoryError):
        raise
    except Exception as exc:  # what trimesh raises on a damaged file is an open set
        raise InvalidFileError(path, f"not a readable {ext} mesh "
                                     f"({_one_line(exc) or type(exc).__name__})") from None
    if len(vertices) == 0:
        raise InvalidFileError(path, f"no vertices: an empty or unreadable {ext} mesh")
    if len(faces) and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise InvalidFileError(path, "a face refers to a vertex the mesh does not have")
    # STL stores each triangle's corners on their own: merge the exact duplicates, in
    # the order of their first appearance
    _, first, inverse = np.unique(vertices, axis=0, return_index=True, return_inverse=True)
    if len(first) < len(vertices):
        order = np.argsort(first)
        rank = np.empty_like(order)
        rank[order] = np.arange(len(order))
        vertices = vertices[first[order]]
        faces = rank[inverse.reshape(-1)][faces]
    if len(faces) == 0:
        return vertices, None
    with np.errstate(invalid="ignore", divide="ignore"):
        normals = np.asarray(trimesh.Trimesh(vertices, faces, process=False).vertex_normals,
                             dtype=float)
    used = np.zeros(len(vertices), dtype=bool)
    used[faces.reshape(-1)] = True
    length = np.linalg.norm(normals, axis=1)
    if not used.all() or np.any(length[np.isfinite(length)] < ZERO_LENGTH):
        return vertices, None  # a vertex that no face gives a normal: estimate them all
    return vertices, normals
