"""Clouds as recordings come (issue 26, part 2): every input written by the tool a user has.

PCD ``binary_compressed`` (Open3D's ``compressed=True`` and PCL's layout built here with
a small LZF compressor), NaN and infinite points (organised PCL clouds, Open3D's
``create_from_depth_image`` with ``project_valid_depth_only=False``), ``.xyzrgb``
(Open3D) and meshes read with trimesh (``.stl``, ``.off``, written by trimesh and by
Open3D); the command line is driven from those files.
"""

from __future__ import annotations

import json
import struct
import sys

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from coverage_opt.cli import main
from coverage_opt.errors import InvalidFileError
from problems.formats import CLOUD_EXTENSIONS, DroppedPoints, load_cloud, read_cloud
from problems.formats.lzf import lzf_decompress

o3d = pytest.importorskip("open3d")
trimesh = pytest.importorskip("trimesh")

# the whole module is in the quick subset of `make test-fast`
pytestmark = pytest.mark.fast

_SETTINGS = settings(max_examples=40, deadline=None,
                     suppress_health_check=[HealthCheck.function_scoped_fixture])


# ---------------------------------------------------------------------- helpers

def lzf_compress(data: bytes) -> bytes:
    """A plain greedy LZF compressor (liblzf's format, not its speed).

    Literal runs of up to 32 bytes; back-references of 3 to 264 bytes up to 8192 bytes
    back, overlapping the bytes they produce when the match runs on (a run of one
    byte is a reference one byte back).
    """
    out = bytearray()
    lit = bytearray()
    table: dict[bytes, int] = {}
    i, n = 0, len(data)

    def flush():
        while lit:
            chunk = lit[:32]
            out.append(len(chunk) - 1)
            out.extend(chunk)
            del lit[:32]

    while i < n:
        key = data[i:i + 3]
        ref = table.get(key) if len(key) == 3 else None
        if len(key) == 3:
            table[key] = i
        if ref is not None and i - ref <= 8192:
            off = i - ref - 1
            length = 3
            while i + length < n and length < 264 and data[ref + length] == data[i + length]:
                length += 1
            flush()
            code = length - 2
            if code < 7:
                out.append(code << 5 | off >> 8)
            else:
                out.append(7 << 5 | off >> 8)
                out.append(code - 7)
            out.append(off & 0xFF)
            i += length
        else:
            lit.append(data[i])
            i += 1
    flush()
    return bytes(out)


def pcl_pcd(fields, width, height=1, mode="binary_compressed"):
    """A PCD file as PCL writes it: ``fields`` is a list of (name, TYPE, SIZE, array).

    Each array has shape (N,) or (N, COUNT), N = width * height. ``binary`` stores the
    points one after another, ``binary_compressed`` the fields one after another,
    LZF-compressed after the two sizes.
    """
    n = width * height
    cols = [(name, t, s, np.asarray(a).reshape(n, -1)) for name, t, s, a in fields]
    code = {("F", 4): "<f4", ("F", 8): "<f8", ("U", 1): "u1", ("U", 4): "<u4",
            ("I", 2): "<i2"}
    head = ("# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n"
            f"FIELDS {' '.join(c[0] for c in cols)}\n"
            f"SIZE {' '.join(str(c[2]) for c in cols)}\n"
            f"TYPE {' '.join(c[1] for c in cols)}\n"
            f"COUNT {' '.join(str(c[3].shape[1]) for c in cols)}\n"
            f"WIDTH {width}\nHEIGHT {height}\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\n"
            f"DATA {mode}\n").encode()
    if mode == "ascii":  # the caller writes the rows
        return head
    if mode == "binary":
        dtype = np.dtype([(name, code[(t, s)], (a.shape[1],)) for name, t, s, a in cols])
        rec = np.empty(n, dtype)
        for name, _, _, a in cols:
            rec[name] = a
        return head + rec.tobytes()
    raw = b"".join(a.astype(code[(t, s)]).tobytes() for _, t, s, a in cols)
    packed = lzf_compress(raw)
    return head + struct.pack("<II", len(packed), len(raw)) + packed


def problem_of(path, **kw):
    with pytest.raises(InvalidFileError) as info:
        load_cloud(path, **kw)
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith(str(path)), msg
    return info.value.problem


def _bowl(n_side=20, scale=1.0):
    g = np.linspace(-60, 60, n_side)
    x, y = np.meshgrid(g, g)
    z = 30 + 0.01 * (x ** 2 + y ** 2)
    return np.column_stack([x.ravel(), y.ravel(), z.ravel()]) * scale


def _o3d_cloud(points, normals=None, colors=None):
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    if normals is not None:
        pc.normals = o3d.utility.Vector3dVector(normals)
    if colors is not None:
        pc.colors = o3d.utility.Vector3dVector(colors)
    return pc


def _depth_cloud(f=0, w=32, h=24, hole=(slice(0, 6), slice(0, 10))):
    """Open3D's cloud of a depth image with a hole (zero depth), invalid pixels kept."""
    depth = np.full((h, w), 450 + 5 * f, np.uint16)
    depth += (np.arange(w)[None, :] % 7).astype(np.uint16)
    depth[hole] = 0
    intr = o3d.camera.PinholeCameraIntrinsic(w, h, 30.0, 30.0, w / 2, h / 2)
    return o3d.geometry.PointCloud.create_from_depth_image(
        o3d.geometry.Image(depth), intr, depth_scale=1000.0, project_valid_depth_only=False)


# ------------------------------------------------------------------------- LZF

_pieces = st.lists(st.tuples(st.binary(min_size=1, max_size=9), st.integers(1, 80)),
                   max_size=12).map(lambda ps: b"".join(b * k for b, k in ps))


@_SETTINGS
@given(data=st.one_of(_pieces, st.binary(max_size=300)))
def test_lzf_round_trip(data):
    packed = lzf_compress(data)
    assert lzf_decompress(packed, len(data)) == data


def test_lzf_long_references_and_overlap():
    data = b"\x00" * 5000 + bytes(range(256)) * 3 + b"xyz" * 400
    packed = lzf_compress(data)
    assert len(packed) < len(data) // 10  # back-references of 264 bytes, overlapping
    assert lzf_decompress(packed, len(data)) == data


@pytest.mark.parametrize("stream,size,expect", [
    (bytes([5]) + b"abc", 6, "literal run at byte 0 runs past the end"),
    (bytes([0x20, 0]), 3, "points 1 bytes back, before the start"),
    (bytes([2]) + b"abc" + bytes([0xE0]), 300, "back-reference at byte 4 runs past the end"),
    (bytes([2]) + b"abc" + bytes([0xE0, 5]), 300, "back-reference at byte 4 runs past the end"),
    (bytes([2]) + b"abc", 4, "decompresses to 3 bytes, 4 declared"),
    (bytes([2]) + b"abc", 2, "more than the 2 bytes declared"),
    (bytes([2]) + b"abc" + bytes([0x20, 2]), 5, "more than the 5 bytes declared"),
])
def test_lzf_malformed(stream, size, expect):
    with pytest.raises(ValueError, match=expect):
        lzf_decompress(stream, size)


# ------------------------------------------------------- PCD binary_compressed

@pytest.mark.parametrize("normals,colors", [(False, False), (True, False), (True, True),
                                            (False, True)])
def test_pcd_compressed_written_by_open3d(tmp_path, normals, colors):
    rng = np.random.default_rng(1)
    pts = _bowl()
    nrm = rng.normal(size=pts.shape) if normals else None
    col = rng.uniform(0, 1, pts.shape) if colors else None
    f = tmp_path / "o3d.pcd"
    assert o3d.io.write_point_cloud(str(f), _o3d_cloud(pts, nrm, col), compressed=True)
    assert b"DATA binary_compressed\n" in f.read_bytes()[:400]
    p, n = read_cloud(f)
    np.testing.assert_allclose(p, pts, atol=1e-4)
    if normals:
        np.testing.assert_allclose(n, nrm / np.linalg.norm(nrm, axis=1)[:, None], atol=1e-6)
    else:
        assert n is None
    # the same cloud saved uncompressed reads the same
    o3d.io.write_point_cloud(str(tmp_path / "plain.pcd"), _o3d_cloud(pts, nrm, col))
    q, m = read_cloud(tmp_path / "plain.pcd")
    np.testing.assert_array_equal(p, q)
    assert (m is None) == (n is None)


def test_pcd_compressed_pcl_layout(tmp_path):
    """Fields as PCL stores them: x y z, packed rgb, intensity, a COUNT 3 field,
    normals and curvature, the fields one after another."""
    rng = np.random.default_rng(2)
    pts = _bowl(12)
    n = len(pts)
    nrm = rng.normal(size=(n, 3))
    fields = [("x", "F", 4, pts[:, 0]), ("y", "F", 4, pts[:, 1]), ("z", "F", 4, pts[:, 2]),
              ("rgb", "F", 4, rng.uniform(0, 1, n)), ("intensity", "F", 4, rng.uniform(0, 9, n)),
              ("label", "U", 4, np.arange(n) % 5), ("hist", "F", 4, rng.uniform(0, 1, (n, 3))),
              ("normal_x", "F", 4, nrm[:, 0]), ("normal_y", "F", 4, nrm[:, 1]),
              ("normal_z", "F", 4, nrm[:, 2]), ("curvature", "F", 4, np.zeros(n))]
    f = tmp_path / "pcl.pcd"
    f.write_bytes(pcl_pcd(fields, 12, 12))
    p, m = read_cloud(f)
    np.testing.assert_allclose(p, pts.astype("f4"))
    np.testing.assert_allclose(m, nrm / np.linalg.norm(nrm, axis=1)[:, None], atol=1e-6)
    # the same fields stored point by point (DATA binary) give the same cloud
    g = tmp_path / "pcl_binary.pcd"
    g.write_bytes(pcl_pcd(fields, 12, 12, mode="binary"))
    q, k = read_cloud(g)
    np.testing.assert_array_equal(p, q)
    np.testing.assert_array_equal(m, k)


def _xyz_fields(pts):
    return [("x", "F", 4, pts[:, 0]), ("y", "F", 4, pts[:, 1]), ("z", "F", 4, pts[:, 2])]


def _sized(data: bytes, packed: int | None = None, raw: int | None = None) -> bytes:
    """``data`` (a compressed PCD) with its two sizes replaced."""
    at = data.index(b"DATA binary_compressed\n") + len(b"DATA binary_compressed\n")
    p0, r0 = struct.unpack_from("<II", data, at)
    return data[:at] + struct.pack("<II", p0 if packed is None else packed,
                                   r0 if raw is None else raw) + data[at + 8:]


def test_pcd_compressed_malformed(tmp_path):
    good = pcl_pcd(_xyz_fields(_bowl(5)), 25)
    at = good.index(b"DATA binary_compressed\n") + len(b"DATA binary_compressed\n")
    packed, raw = struct.unpack_from("<II", good, at)
    cases = {
        "sizes.pcd": (good[:at + 5], "needs 8 bytes of sizes, the file holds 5"),
        "raw.pcd": (_sized(good, raw=raw + 4), f"decompresses to {raw + 4} bytes, but 25 "
                                               f"points of 12 bytes are {raw}"),
        "short.pcd": (good[:-3], f"the compressed data is {packed} bytes, the file holds "
                                 f"{packed - 3}"),
        "long.pcd": (good + b"\0\0", f"longer than its compressed size: {packed} bytes declared, 2 bytes more"),
        "expand.pcd": (_sized(good[:at + 8] + b"\x00a", packed=2), "2 compressed bytes "
                                                                   "cannot decompress"),
        "lzf.pcd": (good[:at + 8] + bytes([0x20, 0x40]) + good[at + 10:],
                    "malformed PCD body (LZF): a back-reference at byte 0"),
        "mode.pcd": (good.replace(b"binary_compressed", b"binary_zipped"),
                     "expected ascii, binary or binary_compressed"),
    }
    for name, (data, expect) in cases.items():
        (tmp_path / name).write_bytes(data)
        assert expect in problem_of(tmp_path / name), name


def test_pcd_compressed_read_limit(tmp_path, monkeypatch):
    f = tmp_path / "zeros.pcd"
    f.write_bytes(pcl_pcd(_xyz_fields(np.zeros((200_000, 3))), 200_000))
    assert f.stat().st_size < 100_000
    monkeypatch.setenv("COVERAGE_OPT_MAX_READ_MB", "1")
    assert "decompresses to 2.3 MiB, larger than the read limit of 1.0 MiB" in problem_of(f)


def test_pcd_compressed_decodes_fast_enough(tmp_path):
    """200,000 points with normals and colours (5.6 MB) in well under a few seconds."""
    import time

    rng = np.random.default_rng(3)
    n = 200_000
    pts = rng.uniform(-50, 50, (n, 3))
    f = tmp_path / "big.pcd"
    o3d.io.write_point_cloud(str(f), _o3d_cloud(pts, rng.normal(size=(n, 3)),
                                                rng.uniform(0, 1, (n, 3))), compressed=True)
    t = time.perf_counter()
    p, _ = read_cloud(f)
    assert time.perf_counter() - t < 5.0  # about 0.2 s on a laptop core
    np.testing.assert_allclose(p, pts, atol=1e-4)


# ------------------------------------------------------------ NaN and infinity

def test_organised_pcl_cloud_with_nan(tmp_path):
    w, h = 16, 12
    pts = _bowl(16)[:w * h].copy()
    pts[:w * h:7] = np.nan  # PCL marks the pixels without depth with NaN x, y, z
    pts[5, 2] = np.inf
    bad = ~np.isfinite(pts).all(axis=1)
    rgb = np.full(w * h, 0.5)
    for mode in ("binary_compressed", "binary"):
        f = tmp_path / f"org_{mode}.pcd"
        f.write_bytes(pcl_pcd(_xyz_fields(pts) + [("rgb", "F", 4, rgb)], w, h, mode=mode))
        seen = []
        p, n = read_cloud(f, report=seen.append)
        assert n is None and len(p) == w * h - bad.sum()
        np.testing.assert_allclose(p, pts[~bad].astype("f4"))
        assert seen == [DroppedPoints(str(f), int(bad.sum()), w * h, False)]
        assert str(seen[0]) == (f"{f}: dropped {bad.sum()} of {w * h} points with NaN or "
                                "infinite coordinates")
        assert problem_of(f, strict=True) == (f"point 0 has a NaN or infinite coordinate "
                                              f"({bad.sum()} such points)")


def test_depth_image_cloud_with_invalid_pixels(tmp_path):
    pc = _depth_cloud()
    pts = np.asarray(pc.points)
    bad = int(np.isnan(pts).any(axis=1).sum())
    assert bad == 60  # the hole of 6 x 10 pixels
    for name, kw in [("d.ply", {}), ("d_ascii.ply", {"write_ascii": True}), ("d.pcd", {}),
                     ("d_ascii.pcd", {"write_ascii": True}), ("d_comp.pcd", {"compressed": True}),
                     ("d.xyz", {})]:
        f = tmp_path / name
        assert o3d.io.write_point_cloud(str(f), pc, **kw)
        seen = []
        p, _ = load_cloud(f, units="m", report=seen.append)
        assert [(s.dropped, s.total) for s in seen] == [(bad, len(pts))], name
        np.testing.assert_allclose(p, 1000 * pts[~np.isnan(pts).any(axis=1)], atol=1e-3)
        assert "has a NaN or infinite coordinate (60 such points)" in problem_of(f, strict=True)


_FORMATS = ("npy", "pcd_ascii", "pcd_binary", "xyzn")


def _write_cloud(path_stem, fmt, pts, nrm):
    if fmt == "npy":
        f = path_stem.with_suffix(".npy")
        np.save(f, np.hstack([pts, nrm]))
    elif fmt == "xyzn":
        f = path_stem.with_suffix(".xyzn")
        np.savetxt(f, np.hstack([pts, nrm]))
    else:
        f = path_stem.with_suffix(".pcd")
        fields = _xyz_fields(pts) + [(f"normal_{c}", "F", 8, nrm[:, i])
                                     for i, c in enumerate("xyz")]
        fields = [(name, "F", 8, a) for name, _, _, a in fields]
        if fmt == "pcd_binary":
            f.write_bytes(pcl_pcd(fields, len(pts), mode="binary"))
        else:
            head = pcl_pcd(fields, len(pts), mode="ascii").decode()
            body = "\n".join(" ".join(repr(float(v)) for v in row)
                             for row in np.hstack([pts, nrm]))
            f.write_text(head + body + "\n")
    return f


@_SETTINGS
@given(data=st.data())
def test_random_non_finite_rows_are_dropped_and_counted(tmp_path_factory, data):
    n = data.draw(st.integers(3, 40), label="n")
    fmt = data.draw(st.sampled_from(_FORMATS), label="format")
    rng = np.random.default_rng(data.draw(st.integers(0, 2 ** 16), label="seed"))
    pts = rng.uniform(-50, 50, (n, 3))
    nrm = rng.normal(size=(n, 3)) + [0, 0, 3]
    mask = np.array(data.draw(st.lists(st.booleans(), min_size=n, max_size=n), label="mask"))
    normal_rows = mask & rng.integers(0, 2, n).astype(bool)
    for i in np.flatnonzero(mask):
        target = nrm if normal_rows[i] else pts
        target[i, rng.integers(0, 3)] = rng.choice([np.nan, np.inf, -np.inf])
    f = _write_cloud(tmp_path_factory.mktemp("nan") / "cloud", fmt, pts, nrm)
    kept = n - int(mask.sum())
    seen = []
    if kept < 3:
        problem = problem_of(f, report=seen.append)
        assert ("no finite point" if kept == 0 else f"only {kept} of the {n} points") in problem
        assert not seen
        return
    p, m = load_cloud(f, report=seen.append)
    np.testing.assert_allclose(p, pts[~mask])
    assert len(m) == kept
    if mask.any():
        assert len(seen) == 1 and (seen[0].dropped, seen[0].total) == (int(mask.sum()), n)
        assert seen[0].normals == bool(normal_rows.any())
        assert "NaN or infinite" in problem_of(f, strict=True)
    else:
        assert not seen
        load_cloud(f, strict=True)


def test_a_cloud_without_a_finite_point(tmp_path):
    f = tmp_path / "nan.xyz"
    f.write_text("nan nan nan\ninf 0 0\n0 nan 0\n1 -inf 2\n")
    assert problem_of(f) == "no finite point: all 4 points have NaN or infinite coordinates"
    f.write_text("nan nan nan\n0 0 0\n1 1 1\n0 1 0\n")
    assert len(load_cloud(f)[0]) == 3
    f.write_text("nan nan nan\n0 0 0\n1 1 1\n")
    assert problem_of(f) == ("only 2 of the 3 points are left after dropping those with NaN "
                             "or infinite coordinates; at least 3 are needed")


def test_cli_scene_from_depth_clouds(tmp_path, capsys):
    from coverage_opt.io import load_instance
    from problems.scenes import load_scene

    d = tmp_path / "rec"
    d.mkdir()
    for f in range(3):
        # frame 1 without a hole: no line for it
        pc = _depth_cloud(f, hole=(slice(0, 0), slice(0, 0)) if f == 1 else (slice(0, 6),
                                                                           slice(0, 10)))
        o3d.io.write_point_cloud(str(d / f"frame_{f}.pcd"), pc, compressed=f == 2)
    out = tmp_path / "scene.npz"
    rc = main(["scene", "--clouds", str(d), "--units", "m", "--points", "300", "-o", str(out)])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    lines = [ln for ln in cap.err.splitlines() if "dropped" in ln]
    assert lines == [f"{d / f'frame_{f}.pcd'}: dropped 60 of 768 points with NaN or infinite "
                     "coordinates" for f in (0, 2)], cap.err
    scene = load_scene(out)
    assert scene.points.shape == (3, 300, 3) and np.isfinite(scene.points).all()
    assert scene.metadata["dropped"] == 120
    assert scene.metadata["counts"] == [708, 768, 708]
    inst_file = tmp_path / "inst.json"
    assert main(["instance", "--scene", str(out), "--frame", "2", "-o", str(inst_file)]) == 0
    assert load_instance(inst_file).n_points == 300
    # --strict refuses instead: one line, no traceback, no scene
    out2 = tmp_path / "strict.npz"
    capsys.readouterr()
    rc = main(["scene", "--clouds", str(d), "--units", "m", "--strict", "-o", str(out2)])
    err = capsys.readouterr().err
    assert rc == 1 and err.count("\n") == 1 and "Traceback" not in err, err
    assert "frame_0.pcd: point 0 has a NaN or infinite coordinate (60 such points)" in err
    assert not out2.exists()
    rc = main(["scene", "--strict", "-o", str(out2)])
    assert rc == 1 and "--strict go with --clouds" in capsys.readouterr().err


def test_cli_instance_points_with_nan(tmp_path, capsys):
    from coverage_opt.io import load_instance

    pts = _bowl(20)
    pts[::9] = np.nan
    f = tmp_path / "cloud.pcd"
    assert o3d.io.write_point_cloud(str(f), _o3d_cloud(pts), compressed=True)
    out = tmp_path / "inst.json"
    base = ["instance", "--points", str(f), "--tool-tip", "0,0,85", "--frame", "0"]
    rc = main(base + ["-o", str(out)])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    assert cap.err.strip() == f"{f}: dropped 45 of 400 points with NaN or infinite coordinates"
    assert load_instance(out).n_points == 355
    meta = json.loads(out.read_text())["metadata"]["scene_metadata"]
    assert meta["dropped"] == 45
    rc = main(base + ["--strict", "-o", str(tmp_path / "strict.json")])
    err = capsys.readouterr().err
    assert rc == 1 and err.count("\n") == 1 and "point 0 has a NaN" in err, err
    rc = main(["instance", "--frame", "0", "--strict"])
    assert rc == 1 and "--strict go with --points" in capsys.readouterr().err


def test_live_clouds_strict_pass_through(tmp_path):
    from coverage_opt.live.replay import cloud_frames

    d = tmp_path / "rec"
    d.mkdir()
    for f in range(2):
        o3d.io.write_point_cloud(str(d / f"f{f}.ply"), _depth_cloud(f))
    seen = []
    frames = list(cloud_frames(d, units="m", report=seen.append))
    assert [len(fr.points) for fr in frames] == [708, 708] and len(seen) == 2
    with pytest.raises(InvalidFileError, match="NaN or infinite"):
        list(cloud_frames(d, units="m", strict=True))


# ----------------------------------------------------------------------- .xyzrgb

def test_xyzrgb_written_by_open3d(tmp_path):
    rng = np.random.default_rng(4)
    pts = _bowl()
    f = tmp_path / "c.xyzrgb"
    assert o3d.io.write_point_cloud(str(f), _o3d_cloud(pts, colors=rng.uniform(0, 1,
                                                                             pts.shape)))
    assert len(f.read_text().splitlines()[0].split()) == 6
    p, n = read_cloud(f)
    np.testing.assert_allclose(p, pts, atol=1e-6)
    assert n is None
    assert ".xyzrgb" in CLOUD_EXTENSIONS


def test_xyzrgb_by_hand(tmp_path):
    f = tmp_path / "c.xyzrgb"
    f.write_text("0 0 0 1 0 0\n10 0 0 0 1 0\n0 10 0 0 0 1\nnan 0 0 1 1 1\n")
    seen = []
    assert load_cloud(f, report=seen.append)[0].tolist() == [[0, 0, 0], [10, 0, 0], [0, 10, 0]]
    assert len(seen) == 1 and seen[0].dropped == 1
    f.write_text("0 0 0 1 0 0\n10 0 0 0 1\n0 10 0 0 0 1\n")
    assert problem_of(f) == "line 2: expected 6 columns, got 5"
    f.write_text("0 0 0 1 0 0\n10 0 0 0 1 red\n0 10 0 0 0 1\n")
    assert problem_of(f) == "line 2: 'red' is not a number"


# ------------------------------------------------------------------------ meshes

def _sphere():
    m = trimesh.creation.icosphere(subdivisions=2, radius=50.0)
    return m


def _check_outward(points, normals):
    assert normals is not None and len(normals) == len(points)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0)
    radial = points / np.linalg.norm(points, axis=1)[:, None]
    assert np.all(np.sum(normals * radial, axis=1) > 0.95)


@pytest.mark.parametrize("name,file_type", [("m.stl", "stl"), ("m_ascii.stl", "stl_ascii"),
                                            ("m.off", "off")])
def test_mesh_written_by_trimesh(tmp_path, name, file_type):
    m = _sphere()
    f = tmp_path / name
    m.export(str(f), file_type=file_type)
    p, n = read_cloud(f)
    assert p.shape == (162, 3)  # STL's corners merged back into the mesh's vertices
    # the same vertices, and trimesh's vertex normals
    order_p = np.lexsort(np.round(p, 3).T)
    order_m = np.lexsort(np.round(m.vertices, 3).T)
    np.testing.assert_allclose(p[order_p], m.vertices[order_m], atol=1e-4)
    np.testing.assert_allclose(n[order_p], m.vertex_normals[order_m], atol=1e-5)
    _check_outward(p, n)
    if name.endswith(".off"):  # OFF keeps the vertex order
        np.testing.assert_allclose(p, m.vertices, atol=1e-6)


@pytest.mark.parametrize("name", ["o.stl", "o.off"])
def test_mesh_written_by_open3d(tmp_path, name):
    mesh = o3d.geometry.TriangleMesh.create_sphere(radius=50.0, resolution=12)
    mesh.compute_triangle_normals()
    f = tmp_path / name
    assert o3d.io.write_triangle_mesh(str(f), mesh)
    p, n = read_cloud(f)
    assert len(p) == len(mesh.vertices)
    _check_outward(p, n)


def test_mesh_faces_reversed_normals_follow(tmp_path):
    m = _sphere()
    m.invert()  # the faces wound the other way: the normals point inward
    f = tmp_path / "inward.off"
    m.export(str(f))
    p, n = read_cloud(f)
    _check_outward(p, -n)


def test_mesh_without_faces_or_with_a_stray_vertex(tmp_path):
    f = tmp_path / "points.off"
    f.write_text("OFF\n4 0 0\n0 0 0\n10 0 0\n0 10 0\n0 0 10\n")
    p, n = read_cloud(f)
    assert p.shape == (4, 3) and n is None  # normals estimated, as for other clouds
    f.write_text("OFF\n5 1 0\n0 0 0\n10 0 0\n0 10 0\n5 5 5\n0 0 10\n3 0 1 2\n")
    p, n = read_cloud(f)
    assert p.shape == (5, 3) and n is None  # a vertex no face uses: all normals estimated
    f.write_text("OFF\n4 1 0\n0 0 0\n10 0 0\n0 10 0\nnan 0 0\n3 0 1 2\n")
    seen = []
    p, n = read_cloud(f, report=seen.append)
    assert p.shape == (3, 3) and len(seen) == 1 and seen[0].dropped == 1


@pytest.mark.parametrize("name,data,expect", [
    ("junk.off", b"OFF\n3 1 0\n0 0 0\n1 zero 0\n", "not a readable .off mesh (could not "
                                                   "convert string to float: 'zero')"),
    ("face.off", b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n", "not a readable .off mesh"),
    ("text.off", b"hello\n", "not a readable .off mesh"),
    ("junk.stl", b"solid x\nfacet normal 0 0 1\n outer loop\nvertex 0 0\nendsolid\n",
     "no vertices: an empty or unreadable .stl mesh"),
    ("zeros.stl", b"\x00" * 50, "no vertices: an empty or unreadable .stl mesh"),
])
def test_mesh_malformed(tmp_path, name, data, expect, capsys):
    f = tmp_path / name
    f.write_bytes(data)
    assert expect in problem_of(f)
    rc = main(["instance", "--points", str(f), "--tool-tip", "0,0,85", "--frame", "0"])
    err = capsys.readouterr().err
    assert rc == 1 and err.count("\n") == 1 and str(f) in err and "Traceback" not in err, err


def test_mesh_truncated_binary_stl(tmp_path):
    f = tmp_path / "cut.stl"
    _sphere().export(str(f))
    f.write_bytes(f.read_bytes()[:300])
    assert "mesh" in problem_of(f)


def test_mesh_without_trimesh(tmp_path, monkeypatch, capsys):
    f = tmp_path / "m.stl"
    _sphere().export(str(f))
    monkeypatch.setitem(sys.modules, "trimesh", None)  # import trimesh now fails
    assert problem_of(f) == ("reading .stl meshes needs trimesh, which is not installed: "
                             "pip install 'coverage-opt[formats]'")
    rc = main(["instance", "--points", str(f), "--tool-tip", "0,0,85", "--frame", "0"])
    err = capsys.readouterr().err
    assert rc == 1 and err.count("\n") == 1 and "pip install" in err, err


def test_cli_instance_from_meshes(tmp_path, capsys):
    from coverage_opt.io import load_instance

    m = _sphere()
    m.apply_translation([0, 0, 20])
    for name in ("m.stl", "m.off"):
        f = tmp_path / name
        m.export(str(f))
        out = tmp_path / f"{name}.json"
        rc = main(["instance", "--points", str(f), "--tool-tip", "0,0,85", "--frame", "0",
                   "-o", str(out)])
        cap = capsys.readouterr()
        assert rc == 0, cap.err
        assert load_instance(out).n_points == 162 and "dropped" not in cap.err


def test_cli_scene_from_meshes(tmp_path, capsys):
    from problems.scenes import load_scene

    d = tmp_path / "meshes"
    d.mkdir()
    for f in range(3):
        m = _sphere()
        m.apply_translation([0, 0, 20 + f])
        m.export(str(d / f"mesh_{f}.stl"))
    out = tmp_path / "scene.npz"
    rc = main(["scene", "--clouds", str(d), "-o", str(out)])
    assert rc == 0, capsys.readouterr().err
    s = load_scene(out)
    assert s.points.shape == (3, 162, 3) and s.metadata["normals"] == "given"
    assert s.metadata["dropped"] == 0
