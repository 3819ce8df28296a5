"""The tool track of a recorded sequence: a CSV of the tool tip (and rotation) per frame.

A header names ``frame, x, y, z`` (the tip, in the clouds' unit) and optionally
``rot_x, rot_y`` (radians); one row per frame, frames ``0 .. F-1`` each exactly once,
in any order. The velocity is the forward difference of the tip (the last frame
repeats the one before).
"""

from __future__ import annotations

import os
import re

import numpy as np

from coverage_opt.errors import InvalidFileError
from coverage_opt.files import read_bytes
from problems.formats.checks import MAX_COORDINATE
from problems.formats.text import is_number

__all__ = ["read_tool_track", "MAX_ROTATION"]

#: Largest tool rotation (rad) a track may hold: one full turn either way.
MAX_ROTATION = 2 * np.pi


def read_tool_track(path: str | os.PathLike[str], n_frames: int, factor: float = 1.0
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tool tip (F, 3) in mm, velocity (F, 3) and rotation (F, 2) from a track CSV.

    Parameters
    ----------
    path : path-like
        CSV with header ``frame, x, y, z[, rot_x, rot_y]`` (comma, semicolon or
        whitespace separated; ``#`` comments and blank lines ignored).
    n_frames : int
        Frames of the sequence: the track needs each of ``0 .. n_frames - 1`` once.
    factor : float
        Unit factor of x, y, z to mm (the clouds').

    Returns
    -------
    tip, velocity : ndarray (F, 3)
        Tool tip (mm) and its forward difference (mm per frame).
    rotation : ndarray (F, 2)
        Tool rotation about X and Y (rad); zeros without ``rot_x, rot_y`` columns.

    Raises
    ------
    InvalidFileError
        On a missing or unreadable file, a header without ``frame, x, y, z``, a row
        that does not parse, or frames missing, repeated or out of range.
    """
    try:
        text = read_bytes(path).decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InvalidFileError(path, f"cannot be read ({exc})") from None
    rows = [(i + 1, ln.strip()) for i, ln in enumerate(text.splitlines())]
    rows = [(i, ln) for i, ln in rows if ln and not ln.startswith("#")]
    if not rows:
        raise InvalidFileError(path, "empty tool track (expected a header frame,x,y,z)")
    first = rows[0][1]
    delim = "," if "," in first else (";" if ";" in first else None)

    def split(line: str) -> list[str]:
        """The fields of ``line``, split at the header's delimiter.

        Parameters
        ----------
        line : str
            A row of the track.

        Returns
        -------
        list of str
        """
        return [c.strip() for c in line.split(delim)] if delim else line.split()

    names = [c.strip("\"'").lower() for c in split(first)]
    need = ["frame", "x", "y", "z"]
    missing = [n for n in need if n not in names]
    if missing:
        raise InvalidFileError(path, f"the tool track's header lacks {', '.join(missing)} "
                                     f"(expected frame, x, y, z[, rot_x, rot_y]; got "
                                     f"{', '.join(names)})")
    rot = [n for n in ("rot_x", "rot_y") if n in names]
    if len(rot) == 1:
        raise InvalidFileError(path, "the tool track has only one of rot_x, rot_y")
    cols = [names.index(n) for n in need + rot]
    tip = np.full((n_frames, 3), np.nan)
    rotation = np.zeros((n_frames, 2))
    seen = np.zeros(n_frames, dtype=bool)
    for lineno, line in rows[1:]:
        t = split(line)
        if len(t) != len(names):
            raise InvalidFileError(path, f"line {lineno}: expected {len(names)} columns, "
                                         f"got {len(t)}")
        vals = [t[c] for c in cols]
        if not re.fullmatch(r"[0-9]+", vals[0]):
            raise InvalidFileError(path, f"line {lineno}: frame {vals[0]!r} is not a "
                                         "non-negative integer")
        for v in vals[1:]:
            if not is_number(v):
                raise InvalidFileError(path, f"line {lineno}: {v!r} is not a number")
        f = int(vals[0])
        if f >= n_frames:
            raise InvalidFileError(path, f"line {lineno}: frame {f} is out of range: the "
                                         f"sequence has frames 0 to {n_frames - 1}")
        if seen[f]:
            raise InvalidFileError(path, f"line {lineno}: frame {f} appears twice")
        seen[f] = True
        nums = np.array([float(v) for v in vals[1:]])
        if not np.all(np.isfinite(nums)):
            raise InvalidFileError(path, f"line {lineno}: NaN or infinite value")
        if np.any(np.abs(nums[:3]) > MAX_COORDINATE):  # 1e308: finite, but no scene
            raise InvalidFileError(path, f"line {lineno}: frame {vals[0]}: a tip coordinate "
                                         f"of magnitude {float(np.max(np.abs(nums[:3]))):.3g}, "
                                         f"above the limit {MAX_COORDINATE:.0e}")
        if rot and np.any(np.abs(nums[3:5]) > MAX_ROTATION):
            raise InvalidFileError(path, f"line {lineno}: frame {vals[0]}: a rotation of "
                                         f"{float(np.max(np.abs(nums[3:5]))):.3g} rad, above "
                                         f"{MAX_ROTATION:g} rad (radians, not degrees?)")
        tip[f] = nums[:3] * factor
        if rot:
            rotation[f] = nums[3:5]
    if not seen.all():
        absent = np.flatnonzero(~seen)
        raise InvalidFileError(path, f"the tool track has no row for frame {int(absent[0])} "
                                     f"({absent.size} of {n_frames} frames missing)")
    return tip, _velocity(tip), rotation


def _velocity(tip: np.ndarray) -> np.ndarray:
    if tip.shape[0] == 1:
        return np.zeros_like(tip)
    vel = np.diff(tip, axis=0)
    return np.vstack([vel, vel[-1:]])
