"""The ``--frames`` argument: a Python slice ``A:B[:STEP]`` or one frame ``F``."""

from __future__ import annotations

from coverage_opt.errors import InvalidParameterError

__all__ = ["parse_frames", "MAX_FRAMES"]

#: Most frames (and highest frame number) ``--frames`` takes without a scene to bound it.
MAX_FRAMES = 10**9


def parse_frames(text: str, n_frames: int | None = None) -> range:
    """Parse ``A:B[:STEP]`` (B exclusive, as a Python slice; B empty: to the end) or ``F``.

    Parameters
    ----------
    text : str
        The ``--frames`` argument.
    n_frames : int, optional
        The scene's frame count: the end of an open slice, and the bound every frame
        must stay below. Without it an open end is an error.

    Returns
    -------
    range
        The frames, at least one.

    Raises
    ------
    InvalidParameterError
        When ``text`` is no such slice, selects no frame or goes past the last frame.

    Examples
    --------
    >>> list(parse_frames("0:10:3"))
    [0, 3, 6, 9]
    >>> parse_frames("5:", 8)
    range(5, 8)
    >>> list(parse_frames("4"))
    [4]
    """
    parts = str(text).split(":")
    if len(parts) > 3 or (len(parts) == 1 and not parts[0].strip()):
        raise InvalidParameterError(f"--frames must be A:B[:STEP] or F, got {text!r}")
    try:
        vals = [int(p) if p.strip() else None for p in parts]
    except ValueError:
        raise InvalidParameterError(f"--frames must be A:B[:STEP] of integers, "
                                    f"got {text!r}") from None
    stop: int | None
    if len(vals) == 1:
        frame = vals[0]
        assert frame is not None  # an empty F is refused above
        start, stop, step = frame, frame + 1, 1
    else:
        start = 0 if vals[0] is None else vals[0]
        stop = vals[1]
        step = 1 if len(vals) < 3 or vals[2] is None else vals[2]
        if stop is None:
            if n_frames is None:
                raise InvalidParameterError(f"--frames {text!r}: an open end needs the "
                                            "scene's frame count")
            stop = n_frames
    if start < 0 or step < 1:
        raise InvalidParameterError(f"--frames {text!r}: need A >= 0 and STEP >= 1")
    # counted with Python integers: len(range) overflows above sys.maxsize (0:10**21)
    count = max(0, (stop - start + step - 1) // step)
    if count == 0:
        raise InvalidParameterError(f"--frames {text!r} selects no frame")
    last = start + (count - 1) * step
    if n_frames is not None and last >= n_frames:
        raise InvalidParameterError(f"--frames {text!r} goes past the last frame "
                                    f"{n_frames - 1} of the scene")
    if count > MAX_FRAMES or last > MAX_FRAMES:
        raise InvalidParameterError(f"--frames {text!r} selects {count:,} frames up to "
                                    f"{last:,}; at most {MAX_FRAMES:,} are supported")
    return range(start, stop, step)
