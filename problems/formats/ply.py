"""PLY files (ASCII and binary), read with plyfile."""

from __future__ import annotations

import re
import warnings

import numpy as np

from coverage_opt.errors import InvalidFileError
from coverage_opt.files import read_bytes
from problems.formats.checks import _normal_columns, _one_line
from problems.formats.text import _NUMBER_CHARS, is_number

__all__ = []

def _ply_header_end(path, data: bytes) -> int:
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or data[3:4] not in (b"\n", b"\r"):
        raise InvalidFileError(path, "not a PLY file (the first line must be 'ply')")
    if end < 0:
        raise InvalidFileError(path, "truncated PLY header (no 'end_header' line)")
    nl = data.find(b"\n", end)
    return len(data) if nl < 0 else nl + 1


def _ascii_comments(data: bytes, offset: int) -> tuple[bytes, int]:
    """The file with non-ASCII bytes of its ``comment`` and ``obj_info`` header lines
    replaced by ``?`` (plyfile decodes the header as ASCII; a scanner's comment in
    UTF-8 made every vertex unreadable), and the new end of the header."""
    head = data[:offset]
    if head.isascii():
        return data, offset
    lines = head.split(b"\n")
    for i, line in enumerate(lines):
        if line.lstrip().startswith((b"comment", b"obj_info")) and not line.isascii():
            lines[i] = bytes(c if c < 128 else 63 for c in line)
    new = b"\n".join(lines)
    return new + data[offset:], len(new)


def _check_ply_header(path, head: str):
    """Checks plyfile leaves to chance: numeric counts, a known format line."""
    for no, line in enumerate(head.splitlines(), 1):
        words = line.split()
        if not words:
            continue
        if words[0] == "element":
            if len(words) != 3 or not re.fullmatch(r"[0-9]+", words[2]):
                raise InvalidFileError(path, f"malformed PLY header: line {no}: expected "
                                             f"'element NAME COUNT', got {_one_line(line)!r}")
        elif words[0] == "format":
            if len(words) != 3 or words[1] not in ("ascii", "binary_little_endian",
                                                   "binary_big_endian"):
                raise InvalidFileError(path, f"malformed PLY header: line {no}: unknown "
                                             f"format {_one_line(line)!r}")
            if words[2] not in ("1.0", "1"):
                raise InvalidFileError(path, f"malformed PLY header: line {no}: unsupported "
                                             f"PLY version {words[2]!r}")


def _check_ascii_ply_body(path, body: str, first_line: int, n_lines: int):
    lines = [(first_line + i, ln) for i, ln in enumerate(body.splitlines()) if ln.strip()]
    if len(lines) > n_lines:
        raise InvalidFileError(path, f"PLY body longer than its counts: the header declares "
                               f"{n_lines} element lines, the body has {len(lines)}")
    for no, ln in lines:
        words = ln.split()
        if not all(_NUMBER_CHARS.issuperset(w) for w in words):
            for w in words:
                if not is_number(w):
                    raise InvalidFileError(path, f"malformed PLY body: line {no}: {w!r} is "
                                                 "not a number")


def _load_ply(path):
    import plyfile

    data = read_bytes(path)
    offset = _ply_header_end(path, data)
    data, offset = _ascii_comments(data, offset)
    head = data[:offset].decode("latin-1")
    _check_ply_header(path, head)
    ascii_body = "format ascii" in head
    import io

    def check_ascii_body():
        if ascii_body:
            counts = sum(int(w.split()[2]) for w in head.splitlines()
                         if w.startswith("element") and len(w.split()) == 3)
            _check_ascii_ply_body(path, data[offset:].decode("latin-1"),
                                  head.count("\n") + 1, counts)

    stream = io.BytesIO(data)
    try:
        with warnings.catch_warnings():  # numpy's "input contained no data" on empty lists
            warnings.simplefilter("ignore", UserWarning)
            ply = plyfile.PlyData.read(stream)
    except MemoryError:
        raise
    except plyfile.PlyElementParseError as exc:
        check_ascii_body()  # a more precise message where it finds one
        what = "truncated" if "early end-of-file" in str(exc) else "malformed"
        raise InvalidFileError(path, f"{what} PLY body ({_one_line(exc)})") from None
    except Exception as exc:  # noqa: BLE001 - plyfile raises many kinds on bad files
        raise InvalidFileError(path, f"malformed PLY file ({_one_line(exc)})") from None
    check_ascii_body()
    if not ascii_body and stream.tell() != len(data):
        raise InvalidFileError(path, f"PLY body longer than its counts: "
                                     f"{len(data) - stream.tell()} bytes after the declared "
                                     "elements")
    names = [e.name for e in ply.elements]
    if "vertex" not in names:
        raise InvalidFileError(path, "the PLY file has no 'vertex' element")
    if names.count("vertex") > 1:
        raise InvalidFileError(path, "the PLY file has more than one 'vertex' element")
    vertex = ply["vertex"]
    props = {p.name: p for p in vertex.properties}
    for name in ("x", "y", "z"):
        if name not in props:
            raise InvalidFileError(path, f"the PLY vertex element has no property {name!r}")
    normal_cols = _normal_columns(path, list(props), "the PLY vertex element")
    wanted = ["x", "y", "z"] + ([list(props)[i] for i in normal_cols] if normal_cols else [])
    for name in wanted:
        if isinstance(props[name], plyfile.PlyListProperty):
            raise InvalidFileError(path, f"PLY vertex property {name!r} is a list, expected a "
                                         "scalar")
    table = np.column_stack([np.asarray(vertex[n], dtype=float) for n in wanted]) \
        if vertex.count else np.zeros((0, len(wanted)))
    return table[:, :3], (table[:, 3:6] if normal_cols else None)
