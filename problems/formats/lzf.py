"""LZF decompression, as PCL's ``DATA binary_compressed`` stores a PCD body.

LZF (liblzf, by Marc Lehmann) is a byte-oriented LZ77 format without a header: the
data is a sequence of tokens, each starting with a control byte ``c``:

- ``c < 32``: a literal run; the next ``c + 1`` bytes are copied as they are;
- ``c >= 32``: a back-reference of length ``(c >> 5) + 2`` (when ``c >> 5`` is 7, the
  next byte is added to it, so 3 to 264 bytes) to the output ``((c & 0x1f) << 8 | b)
  + 1`` bytes back, ``b`` being the byte after the length. The reference may overlap
  the bytes it produces (a run of one repeated byte is a reference one byte back).

The decoder is plain Python over the tokens, with each literal run and each
back-reference copied as one slice.
"""

from __future__ import annotations

__all__ = ["lzf_decompress"]

#: The longest run one back-reference produces: 7 + 255 + 2 bytes, from 3 bytes of
#: input; no valid stream expands more than this many times.
MAX_EXPANSION = 88


def lzf_decompress(data: bytes | bytearray | memoryview, size: int) -> bytes:
    """Decompress an LZF stream whose decompressed size is known.

    Parameters
    ----------
    data : bytes-like
        The compressed stream, nothing before or after it.
    size : int
        The decompressed size the container (e.g. a PCD file) declares.

    Returns
    -------
    bytes
        The ``size`` bytes the stream decompresses to.

    Raises
    ------
    ValueError
        When the stream is malformed: a token that runs past the end of the data, a
        back-reference before the start of the output, or an output longer or
        shorter than ``size``. The message is one line.

    Examples
    --------
    >>> lzf_decompress(bytes([2]) + b"abc" + bytes([0x20 * 4, 2]), 9)
    b'abcabcabc'
    """
    src = bytes(data)
    n = len(src)
    if size < 0:
        raise ValueError(f"negative decompressed size {size}")
    out = bytearray(size)
    ip = op = 0
    while ip < n:
        start = ip  # the token's control byte, named in the errors
        ctrl = src[ip]
        ip += 1
        if ctrl < 32:  # a literal run of ctrl + 1 bytes
            end = ip + ctrl + 1
            if end > n:
                raise ValueError(f"a literal run at byte {start} runs past the end of the "
                                 "data")
            stop = op + ctrl + 1
            if stop > size:
                raise ValueError(f"the data decompresses to more than the {size} bytes "
                                 "declared")
            out[op:stop] = src[ip:end]
            op, ip = stop, end
            continue
        length = ctrl >> 5
        if length == 7:
            if ip >= n:
                raise ValueError(f"a back-reference at byte {start} runs past the end of "
                                 "the data")
            length += src[ip]
            ip += 1
        if ip >= n:
            raise ValueError(f"a back-reference at byte {start} runs past the end of the "
                             "data")
        back = ((ctrl & 0x1F) << 8 | src[ip]) + 1
        ip += 1
        length += 2
        ref = op - back
        if ref < 0:
            raise ValueError(f"a back-reference at byte {start} points {back} bytes back, "
                             f"before the start of the output ({op} bytes so far)")
        stop = op + length
        if stop > size:
            raise ValueError(f"the data decompresses to more than the {size} bytes declared")
        if back >= length:  # no overlap: one slice
            out[op:stop] = out[ref:ref + length]
        else:  # the reference repeats its last `back` bytes
            period = out[ref:op]
            out[op:stop] = (period * (length // back + 1))[:length]
        op = stop
    if op != size:
        raise ValueError(f"the data decompresses to {op} bytes, {size} declared")
    return bytes(out)
