"""Point-cloud loaders, PCA normals and the one-frame cloud scene."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from coverage_opt.cli import main
from coverage_opt.errors import InvalidFileError, InvalidParameterError
from problems.clouds import cloud_scene
from problems.formats import MIN_POINTS, load_cloud
from problems.normals import estimate_normals

# the whole module is in the quick subset of `make test-fast`
pytestmark = pytest.mark.fast

# ---------------------------------------------------------------------- helpers

_FMT = {"ascii": None, "binary_little_endian": "<", "binary_big_endian": ">"}


def write_ply(path, points, normals=None, fmt="ascii", extra=True, faces=True,
              faces_first=False):
    """A PLY file with optional normals, colour/confidence extras and a face element."""
    n = len(points)
    props = [("x", "f8", "double"), ("y", "f8", "double"),
             ("z", "f8", "double")]
    if extra:  # extras sit between the coordinates and the normals on purpose
        props += [("red", "u1", "uchar"), ("confidence", "f4", "float")]
    if normals is not None:
        props += [("nx", "f8", "double"), ("ny", "f8", "double"),
                  ("nz", "f8", "double")]
    cols = {"x": points[:, 0], "y": points[:, 1], "z": points[:, 2]}
    if extra:
        cols["red"] = np.arange(n) % 256
        cols["confidence"] = np.linspace(0, 1, n)
    if normals is not None:
        cols.update(nx=normals[:, 0], ny=normals[:, 1], nz=normals[:, 2])
    tris = [(i, (i + 1) % n, (i + 2) % n) for i in range(max(n - 2, 1))]
    quads = [(0, 1, 2, 3)] if n >= 4 else []
    polys = tris + quads
    vertex_head = [f"element vertex {n}"] + [f"property {t} {name}" for name, _, t in props]
    face_head = [f"element face {len(polys)}", "property list uchar int vertex_indices",
                 "property uchar flags"]
    head = ["ply", f"format {fmt} 1.0", "comment written by the tests", "obj_info none"]
    blocks = [vertex_head] + ([face_head] if faces else [])
    if faces_first:
        blocks.reverse()
    for b in blocks:
        head += b
    head.append("end_header")
    out = ("\n".join(head) + "\n").encode()
    endian = _FMT[fmt]

    def vertex_body():
        if endian is None:
            rows = [" ".join(repr(float(cols[name][i])) if t in ("double", "float")
                             else str(int(cols[name][i])) for name, _, t in props)
                    for i in range(n)]
            return ("\n".join(rows) + "\n").encode() if rows else b""
        rec = np.zeros(n, dtype=[(name, endian + dt) for name, dt, _ in props])
        for name, _, _ in props:
            rec[name] = cols[name]
        return rec.tobytes()

    def face_body():
        if endian is None:
            return "".join(f"{len(f)} {' '.join(map(str, f))} 7\n" for f in polys).encode()
        parts = []
        for f in polys:
            parts.append(np.array([len(f)], dtype="u1").tobytes())
            parts.append(np.array(f, dtype=endian + "i4").tobytes())
            parts.append(np.array([7], dtype="u1").tobytes())
        return b"".join(parts)

    bodies = [vertex_body()] + ([face_body()] if faces else [])
    if faces_first:
        bodies.reverse()
    path.write_bytes(out + b"".join(bodies))
    return path


def sample_cloud(n=60, seed=0):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-100, 100, (n, 3))
    nrm = rng.normal(size=(n, 3))
    return pts, nrm / np.linalg.norm(nrm, axis=1, keepdims=True)


def problem_of(path):
    with pytest.raises(InvalidFileError) as info:
        load_cloud(path)
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith(str(path)), msg
    return info.value.problem


# ----------------------------------------------------------------- round trips

@pytest.mark.parametrize("fmt", list(_FMT))
@pytest.mark.parametrize("with_normals", [False, True])
@pytest.mark.parametrize("extra,faces,faces_first", [(False, False, False),
                                                     (True, True, False),
                                                     (True, True, True)])
def test_ply_round_trip(tmp_path, fmt, with_normals, extra, faces, faces_first):
    pts, nrm = sample_cloud()
    f = write_ply(tmp_path / "c.ply", pts, nrm if with_normals else None, fmt=fmt,
                  extra=extra, faces=faces, faces_first=faces_first)
    p, n = load_cloud(f)
    np.testing.assert_array_equal(p, pts)
    if with_normals:
        np.testing.assert_allclose(n, nrm, atol=1e-15)
    else:
        assert n is None


def test_ply_float32_and_crlf_header(tmp_path):
    pts = np.arange(12, dtype="f4").reshape(4, 3) / 3
    head = ("ply\r\nformat binary_big_endian 1.0\r\nelement vertex 4\r\n"
            "property float x\r\nproperty float y\r\nproperty float z\r\nend_header\r\n")
    f = tmp_path / "c.PLY"
    f.write_bytes(head.encode() + pts.astype(">f4").tobytes())
    p, n = load_cloud(f)
    np.testing.assert_array_equal(p, pts.astype(float))
    assert p.dtype == np.float64 and n is None


def test_ply_normal_x_names(tmp_path):
    f = tmp_path / "c.ply"
    f.write_text("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                 "property float y\nproperty float z\nproperty float normal_x\n"
                 "property float normal_y\nproperty float normal_z\nend_header\n"
                 "0 0 0 0 0 2\n1 0 0 0 0 2\n0 1 0 0 3 0\n")
    _, n = load_cloud(f)
    np.testing.assert_array_equal(n, [[0, 0, 1], [0, 0, 1], [0, 1, 0]])


def test_npy_round_trip(tmp_path):
    pts, nrm = sample_cloud()
    np.save(tmp_path / "a.npy", pts)
    np.save(tmp_path / "b.npy", np.hstack([pts, 3 * nrm]).astype("f4"))
    p, n = load_cloud(tmp_path / "a.npy")
    np.testing.assert_array_equal(p, pts)
    assert n is None
    p, n = load_cloud(tmp_path / "b.npy")
    np.testing.assert_allclose(p, pts.astype("f4"))
    np.testing.assert_allclose(n, nrm, atol=1e-6)  # scaled back to unit length


def test_npz_round_trip(tmp_path):
    pts, nrm = sample_cloud()
    np.savez(tmp_path / "a.npz", points=pts)
    np.savez_compressed(tmp_path / "b.npz", points=pts, normals=nrm, colour=np.ones(3))
    assert load_cloud(tmp_path / "a.npz")[1] is None
    p, n = load_cloud(tmp_path / "b.npz")
    np.testing.assert_array_equal(p, pts)
    np.testing.assert_allclose(n, nrm, atol=1e-15)


@pytest.mark.parametrize("layout", ["plain3", "plain6", "named", "named_reordered",
                                    "semicolon", "spaces"])
def test_csv_round_trip(tmp_path, layout):
    pts, nrm = sample_cloud(20)
    rows6 = [list(map(repr, map(float, r))) for r in np.hstack([pts, nrm])]
    if layout == "plain3":
        text = "\n".join(",".join(r[:3]) for r in rows6)
    elif layout == "plain6":
        text = "# a comment\n\n" + "\n".join(", ".join(r) for r in rows6)
    elif layout == "named":
        text = "X,Y,Z,nx,ny,nz\n" + "\n".join(",".join(r) for r in rows6)
    elif layout == "named_reordered":  # an unused column and columns out of order
        text = "id,nz,z,y,x,ny,nx\n" + "\n".join(
            ",".join([str(i), r[5], r[2], r[1], r[0], r[4], r[3]]) for i, r in enumerate(rows6))
    elif layout == "semicolon":
        text = '"x";"y";"z"\n' + "\n".join(";".join(r[:3]) for r in rows6)
    else:
        text = "x y z nx ny nz\n" + "\n".join("  ".join(r) for r in rows6)
    (tmp_path / "c.csv").write_text(text + "\n")
    p, n = load_cloud(tmp_path / "c.csv")
    np.testing.assert_array_equal(p, pts)
    if layout in ("plain3", "semicolon"):
        assert n is None
    else:
        np.testing.assert_allclose(n, nrm, atol=1e-15)


_finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False, width=64)


@settings(max_examples=25, deadline=None)
@given(pts=arrays(np.float64, st.tuples(st.integers(3, 12), st.just(3)), elements=_finite),
       fmt=st.sampled_from(list(_FMT) + ["csv"]))
def test_round_trip_property(tmp_path_factory, pts, fmt):
    d = tmp_path_factory.mktemp("prop")
    if fmt == "csv":
        f = d / "c.csv"
        f.write_text("\n".join(",".join(map(repr, map(float, r))) for r in pts))
    else:
        f = write_ply(d / "c.ply", pts, fmt=fmt)
    p, n = load_cloud(f)
    np.testing.assert_array_equal(p, pts)
    assert n is None


# -------------------------------------------------------------------- normals

def test_pca_normals_tilted_plane():
    rng = np.random.default_rng(1)
    xy = rng.uniform(-50, 50, (400, 2))
    pts = np.column_stack([xy, 0.3 * xy[:, 0] - 0.2 * xy[:, 1] + 5])
    n = estimate_normals(pts)
    expect = np.array([-0.3, 0.2, 1.0]) / np.linalg.norm([-0.3, 0.2, 1.0])
    np.testing.assert_allclose(n, np.broadcast_to(expect, n.shape), atol=1e-9)


def test_pca_normals_sphere_cap_point_up():
    rng = np.random.default_rng(2)
    r = 80.0
    th = np.arccos(rng.uniform(np.cos(np.deg2rad(50)), 1, 800))
    ph = rng.uniform(0, 2 * np.pi, 800)
    u = np.column_stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)])
    # a cap below the origin too: the outward normals of its top face still point up
    n = estimate_normals(r * u + [10, -20, 30], k=16)
    assert np.all(n[:, 2] >= 0)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-12)
    assert np.min(np.sum(n * u, axis=1)) > 0.99


def test_pca_normals_upside_down_bowl_flipped_to_plus_z():
    g = np.mgrid[-5:6, -5:6].reshape(2, -1).T.astype(float) * 5
    pts = np.column_stack([g, -0.01 * (g**2).sum(axis=1)])  # a dome; PCA sign is arbitrary
    assert np.all(estimate_normals(pts, k=9)[:, 2] > 0)


def test_pca_tie_vertical_plane_is_deterministic():
    g = np.mgrid[0:6, 0:6].reshape(2, -1).T.astype(float)
    wall_x = np.column_stack([np.full(len(g), 3.0), g])     # the plane x = 3
    wall_y = np.column_stack([g[:, 0], np.zeros(len(g)), g[:, 1]])
    np.testing.assert_array_equal(estimate_normals(wall_x, k=8),
                                  np.tile([1.0, 0.0, 0.0], (len(g), 1)))
    np.testing.assert_allclose(estimate_normals(wall_y, k=8),
                               np.tile([0.0, 1.0, 0.0], (len(g), 1)), atol=1e-12)
    assert np.all(estimate_normals(wall_y, k=8)[:, 2] == 0)


def test_pca_small_cloud_and_bad_arguments():
    n = estimate_normals([[0, 0, 0], [1, 0, 0], [0, 1, 0]], k=16)  # k capped at N
    np.testing.assert_allclose(n, np.tile([0, 0, 1.0], (3, 1)), atol=1e-12)
    with pytest.raises(InvalidParameterError, match="at least 3"):
        estimate_normals([[0, 0, 0], [1, 0, 0]])
    with pytest.raises(InvalidParameterError, match="k must be"):
        estimate_normals(np.eye(3), k=2)
    with pytest.raises(InvalidParameterError, match=r"shape \(N, 3\)"):
        estimate_normals(np.zeros((5, 2)))
    with pytest.raises(InvalidParameterError, match="NaN"):
        estimate_normals([[0, 0, 0], [1, 0, 0], [0, np.nan, 0]])


# ---------------------------------------------------------------------- scene

def test_cloud_scene_estimated_and_given(tmp_path):
    pts, nrm = sample_cloud(50)
    pts[:, 2] = 20.0
    np.save(tmp_path / "flat.npy", pts)
    s = cloud_scene(tmp_path / "flat.npy", (1, 2, 3))
    assert (s.n_frames, s.n_points, s.name) == (1, 50, "custom")
    assert s.metadata == {"source": str(tmp_path / "flat.npy"), "units": "mm", "dropped": 0}
    np.testing.assert_allclose(s.normals[0], np.tile([0, 0, 1.0], (50, 1)), atol=1e-12)
    np.testing.assert_array_equal(s.tool_tip, [[1, 2, 3]])
    assert not s.tool_velocity.any() and not s.tool_rotation.any() and not s.wall_offset.any()
    np.save(tmp_path / "given.npy", np.hstack([pts, 5 * nrm]))
    np.testing.assert_allclose(cloud_scene(tmp_path / "given.npy", [0, 0, 0]).normals[0], nrm,
                               atol=1e-12)
    for tip in ([0, 0], [0, np.inf, 0], "abc"):
        with pytest.raises(InvalidParameterError, match="tool_tip"):
            cloud_scene(tmp_path / "flat.npy", tip)


# ------------------------------------------------------------------ bad input

def _ply(tmp_path, text, name="bad.ply"):
    f = tmp_path / name
    f.write_bytes(text.encode() if isinstance(text, str) else text)
    return f


_HEAD = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n" \
        "property float z\nend_header\n"
_BODY = "0 0 0\n1 0 0\n0 1 0\n"


@pytest.mark.parametrize("text,expect", [
    ("plyx\n" + _HEAD[4:] + _BODY, "first line must be 'ply'"),
    (_HEAD.replace("end_header\n", ""), "truncated PLY header"),
    (_HEAD.replace("ascii", "binary_middle_endian"), "unknown format"),
    (_HEAD.replace("1.0", "2.0"), "unsupported PLY version"),
    (_HEAD.replace("format ascii 1.0\n", "") + _BODY, "line 2: expected one of {format"),
    (_HEAD.replace("vertex 3", "vertex three") + _BODY, "expected 'element NAME COUNT'"),
    (_HEAD.replace("float y", "float128 y") + _BODY, "field type 'float128' not in"),
    (_HEAD.replace("element vertex 3\n", "") + _BODY, "malformed PLY file (line 3"),
    (_HEAD.replace("comment", "").replace("end_header", "foo bar\nend_header") + _BODY,
     "line 7: expected one of {element"),
    (_HEAD.replace("vertex", "point") + _BODY, "no 'vertex' element"),
    (_HEAD.replace("property float z\n", "") + _BODY, "row 0: expected end-of-line"),
    (_HEAD.replace("property float z\n", "") + "0 0\n1 0\n0 1\n", "no property 'z'"),
    (_HEAD.replace("end_header", "property float nx\nproperty float ny\nend_header")
     + "0 0 0 0 0\n1 0 0 0 0\n0 1 0 0 0\n", "missing nz"),
    (_HEAD + "0 0 0\n1 0 0\n", "truncated PLY body (element 'vertex': row 2: early end-of-file)"),
    (_HEAD + "0 0 0\n1 0\n0 1 0\n", "row 1: property 'z': early end-of-line"),
    (_HEAD + "0 0 0\n1 0 0\n0 one 0\n", "line 10: 'one' is not a number"),
    (_HEAD + "0 0 0\n1 0 0\n0 nan 0\n", "only 2 of the 3 points are left after dropping those with NaN or infinite coordinates;"),
    (_HEAD.replace("vertex 3", "vertex 2") + "0 0 0\n1 0 0\n", "2 points; at least 3"),
    (_HEAD.replace("end_header", "property list float int idx\nend_header") + _BODY,
     "property 'idx': early end-of-line"),
])
def test_bad_ply_ascii(tmp_path, text, expect):
    assert expect in problem_of(_ply(tmp_path, text))


def test_bad_ply_binary(tmp_path):
    pts, nrm = sample_cloud(10)
    for faces_first in (False, True):
        f = write_ply(tmp_path / "full.ply", pts, nrm, fmt="binary_little_endian",
                      faces_first=faces_first)
        data = f.read_bytes()
        cut = data[:-150] if not faces_first else data[:data.index(b"end_header") + 30]
        assert "truncated PLY body" in problem_of(_ply(tmp_path, cut))
    head = _HEAD.replace("ascii", "binary_little_endian")
    body = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], "<f4").tobytes()
    assert "row 2: property 'x': early end-of-file" in problem_of(_ply(tmp_path, head.encode() + body[:-12]))
    neg = head.replace("element vertex", "element face 1\nproperty list char int v\n"
                                         "element vertex")
    assert "PLY body" in problem_of(
        _ply(tmp_path, neg.encode() + b"\xff" + body))


def test_bad_ply_zero_normal(tmp_path):
    pts = np.eye(3)
    nrm = np.array([[0, 0, 1.0], [0, 0, 0], [0, 0, 0]])
    f = write_ply(tmp_path / "z.ply", pts, nrm, fmt="binary_big_endian")
    assert problem_of(f) == "the normal of point 1 has zero length (2 such normals)"


def test_bad_npy(tmp_path):
    cases = {
        "cols4.npy": (np.zeros((5, 4)), "shape (N, 3) or (N, 6), got (5, 4)"),
        "flat.npy": (np.zeros(9), "got (9,)"),
        "frames.npy": (np.zeros((2, 5, 3)), "got (2, 5, 3)"),
        "text.npy": (np.array([["a", "b", "c"]] * 3), "real numbers"),
        "inf.npy": (np.array([[0, 0, 0], [1, 0, np.inf], [0, 1, 0.0]]),
                    "only 2 of the 3 points are lef"),
        "nannormal.npy": (np.hstack([np.eye(3), [[0, 0, 1], [0, np.nan, 1], [0, 0, 1]]]),
                          "infinite coordinates or normals"),
        "two.npy": (np.zeros((2, 3)), "the cloud has 2 points; at least 3"),
        "none.npy": (np.zeros((0, 3)), "the cloud has 0 points"),
    }
    for name, (arr, expect) in cases.items():
        np.save(tmp_path / name, arr)
        assert expect in problem_of(tmp_path / name), name
    np.save(tmp_path / "obj.npy", np.array([None, 1], dtype=object))
    assert "not a readable .npy" in problem_of(tmp_path / "obj.npy")
    (tmp_path / "junk.npy").write_bytes(b"definitely not numpy")
    assert "not a readable .npy" in problem_of(tmp_path / "junk.npy")


def test_bad_npz(tmp_path, small_scene):
    from problems.scenes import save_scene

    save_scene(small_scene, tmp_path / "scene.npz")
    assert "problems.load_scene" in problem_of(tmp_path / "scene.npz")
    np.savez(tmp_path / "nopoints.npz", xyz=np.zeros((4, 3)))
    assert "no array 'points'" in problem_of(tmp_path / "nopoints.npz")
    np.savez(tmp_path / "mismatch.npz", points=np.zeros((4, 3)), normals=np.ones((3, 3)))
    assert "normals has shape (3, 3) but points has (4, 3)" in problem_of(
        tmp_path / "mismatch.npz")
    np.savez(tmp_path / "cols.npz", points=np.zeros((4, 6)))
    assert "points must have shape (N, 3)" in problem_of(tmp_path / "cols.npz")
    (tmp_path / "junk.npz").write_bytes(b"PK\x03\x04 broken")
    assert "not a readable .npz" in problem_of(tmp_path / "junk.npz")


@pytest.mark.parametrize("text,expect", [
    ("1,2,3,4\n5,6,7,8\n9,10,11,12\n", "the first row has 4 columns; expected 3"),
    ("a,b\n1,2\n", "the header has 2 columns"),
    ("0,0,0\n1,0,0\n1,0\n", "line 3: expected 3 columns, got 2"),
    ("x,y,z\n0,0,0\n1,0,0\n0,zero,0\n", "line 4: 'zero' is not a number"),
    ("x,y,z\n0,0,0\n1,,0\n0,1,0\n", "line 3: '' is not a number"),
    ("x,y,z\n0,0,0\n1,0,nan\n0,1,0\n", "only 2 of the 3 points are lef"),
    ("x,y,z\n0,0,0\n1,0,inf\n0,1,0\n", "only 2 of the 3 points are lef"),
    ("x,y,z,nx,ny,nz\n0,0,0,0,0,1\n1,0,0,0,0,0\n0,1,0,0,0,1\n",
     "the normal of point 1 has zero length"),
    ("x,y,z,nx,ny\n0,0,0,0,0\n1,0,0,0,0\n0,1,0,0,0\n", "missing nz"),
    ("x,y,z\n", "a header but no data rows"),
    ("# only a comment\n\n", "no data rows"),
    ("0,0,0\n1,1,1\n", "the cloud has 2 points"),
])
def test_bad_csv(tmp_path, text, expect):
    (tmp_path / "c.csv").write_text(text)
    assert expect in problem_of(tmp_path / "c.csv")


def test_bad_files_in_general(tmp_path):
    assert problem_of(tmp_path / "missing.ply") == "no such file"
    (tmp_path / "c.las").write_text("0 0 0\n")
    assert "unknown point-cloud extension '.las'" in problem_of(tmp_path / "c.las")
    (tmp_path / "noext").write_text("0 0 0\n")
    assert "'(none)'" in problem_of(tmp_path / "noext")
    (tmp_path / "dir.csv").mkdir()
    assert problem_of(tmp_path / "dir.csv") == "not a regular file"
    for ext in (".npz", ".npy", ".ply", ".csv"):
        (tmp_path / f"empty{ext}").write_bytes(b"")
        assert problem_of(tmp_path / f"empty{ext}") == "empty file"
    (tmp_path / "latin.csv").write_bytes(b"x,y,z\n\xff\xfe,0,0\n")
    assert "not UTF-8" in problem_of(tmp_path / "latin.csv")
    assert MIN_POINTS == 3


# ------------------------------------------------------------------------ CLI

def _abdomen_cloud(n_side=20):
    g = np.linspace(-150, 150, n_side)
    x, y = np.meshgrid(g, g)
    z = 20 + 60 * np.exp(-(x**2 + y**2) / (2 * 50.0**2))
    return np.column_stack([x.ravel(), y.ravel(), z.ravel()])


def test_cli_instance_from_points(tmp_path, capsys):
    from coverage_opt.io import load_instance
    from coverage_opt.model import evaluate

    f = write_ply(tmp_path / "abdomen.ply", _abdomen_cloud(), fmt="binary_little_endian")
    out = tmp_path / "inst.json"
    rc = main(["instance", "--points", str(f), "--tool-tip", "0,0,85", "--frame", "0",
               "-o", str(out)])
    assert rc == 0, capsys.readouterr().err
    inst = load_instance(out)
    assert inst.shape == (6, 9, 400)
    # the cloud lies where the Table 1 cameras look: many points seen twice at "stay"
    assert evaluate(inst, np.zeros(6, dtype=int)).objective > 0
    meta = json.loads(out.read_text())["metadata"]
    assert meta["scene"] == "custom" and meta["scene_metadata"]["source"] == str(f)
    assert "400 points" in capsys.readouterr().out


def test_cli_instance_bad_cloud(tmp_path, capsys):
    f = _ply(tmp_path, _HEAD + "0 0 0\n1 0 0\n")
    out = tmp_path / "inst.json"
    rc = main(["instance", "--points", str(f), "--tool-tip", "0,0,85", "--frame", "0",
               "-o", str(out)])
    err = capsys.readouterr().err
    assert rc == 1
    assert err.count("\n") == 1 and str(f) in err and "truncated PLY body" in err
    assert err.startswith("coverage-opt: error:")
    assert not out.exists()
    rc = main(["instance", "--points", str(f), "--frame", "0"])
    assert rc == 1 and "--tool-tip" in capsys.readouterr().err


@pytest.mark.parametrize("fmt", list(_FMT))
def test_ply_vertex_with_list_property(tmp_path, fmt):
    pts = np.array([[0, 0, 0], [1, 2, 3], [4, 5, 6.5]])
    head = (f"ply\nformat {fmt} 1.0\nelement vertex 3\nproperty double x\n"
            "property list uchar ushort tags\nproperty double y\nproperty double z\n"
            "end_header\n").encode()
    endian = _FMT[fmt]
    rows = []
    for i, (x, y, z) in enumerate(pts):
        tags = list(range(i))
        if endian is None:
            rows.append(f"{x} {len(tags)} {' '.join(map(str, tags))} {y} {z}\n".encode())
        else:
            rows.append(np.array([x], endian + "f8").tobytes()
                        + np.array([len(tags)], "u1").tobytes()
                        + np.array(tags, endian + "u2").tobytes()
                        + np.array([y, z], endian + "f8").tobytes())
    f = _ply(tmp_path, head + b"".join(rows))
    np.testing.assert_array_equal(load_cloud(f)[0], pts)
    # ASCII loses a value ("does not match"); binary runs out of bytes ("truncated")
    assert "PLY body" in problem_of(_ply(tmp_path, head + b"".join(rows)[:-5]))


def test_exported_from_problems():
    import problems

    assert problems.load_cloud is load_cloud and problems.cloud_scene is cloud_scene
    assert problems.estimate_normals is estimate_normals


# ----------------------------------------------------- more formats (PCD, XYZ, OBJ)

def write_pcd(path, points, normals=None, mode="ascii", extra=True):
    """A PCD v0.7 file with optional normals, an rgb field and a 3-wide histogram field."""
    n = len(points)
    fields = [("x", "F", 8, 1), ("y", "F", 8, 1), ("z", "F", 8, 1)]
    if extra:
        fields += [("rgb", "U", 4, 1), ("hist", "F", 4, 3)]
    if normals is not None:
        fields += [("normal_x", "F", 8, 1), ("normal_y", "F", 8, 1), ("normal_z", "F", 8, 1)]
    cols = {"x": points[:, 0], "y": points[:, 1], "z": points[:, 2],
            "rgb": np.arange(n) % 255, "hist": np.ones((n, 3)) / 3}
    if normals is not None:
        cols.update(normal_x=normals[:, 0], normal_y=normals[:, 1], normal_z=normals[:, 2])
    head = ["# .PCD v0.7 - written by the tests", "VERSION 0.7",
            "FIELDS " + " ".join(f[0] for f in fields),
            "SIZE " + " ".join(str(f[2]) for f in fields),
            "TYPE " + " ".join(f[1] for f in fields),
            "COUNT " + " ".join(str(f[3]) for f in fields),
            f"WIDTH {n}", "HEIGHT 1", "VIEWPOINT 0 0 0 1 0 0 0", f"POINTS {n}", f"DATA {mode}"]
    out = ("\n".join(head) + "\n").encode()
    if mode == "ascii":
        rows = []
        for i in range(n):
            vals = []
            for name, t, _, _c in fields:
                v = np.atleast_1d(cols[name][i])
                vals += [repr(float(x)) if t == "F" else str(int(x)) for x in v]
            rows.append(" ".join(vals))
        out += ("\n".join(rows) + "\n").encode()
    else:
        codes = {("F", 8): "<f8", ("F", 4): "<f4", ("U", 4): "<u4"}
        rec = np.zeros(n, dtype=[(name, codes[(t, s)], (c,)) if c > 1 else (name, codes[(t, s)])
                                 for name, t, s, c in fields])
        for name, *_ in fields:
            rec[name] = cols[name]
        out += rec.tobytes()
    path.write_bytes(out)
    return path


@pytest.mark.parametrize("mode", ["ascii", "binary"])
@pytest.mark.parametrize("with_normals", [False, True])
def test_pcd_round_trip(tmp_path, mode, with_normals):
    pts, nrm = sample_cloud()
    f = write_pcd(tmp_path / "c.pcd", pts, nrm if with_normals else None, mode=mode)
    p, n = load_cloud(f)
    np.testing.assert_array_equal(p, pts)
    if with_normals:
        np.testing.assert_allclose(n, nrm, atol=1e-15)
    else:
        assert n is None


def test_text_formats_round_trip(tmp_path):
    pts, nrm = sample_cloud(20)
    rows3 = [" ".join(map(repr, map(float, r))) for r in pts]
    rows6 = [" ".join(map(repr, map(float, r))) for r in np.hstack([pts, nrm])]
    (tmp_path / "c.xyz").write_text("\n".join(r + " 255 0 12" for r in rows3) + "\n")
    (tmp_path / "c.xyzn").write_text("\n".join(rows6) + "\n")
    (tmp_path / "c.pts").write_text(f"{len(pts)}\n" + "\n".join(r + " -1200" for r in rows3))
    (tmp_path / "nocount.pts").write_text("\n".join(r + " 7 1 2 3" for r in rows3))
    (tmp_path / "c.txt").write_text("x,y,z,nx,ny,nz\n" + "\n".join(r.replace(" ", ",")
                                                                     for r in rows6))
    (tmp_path / "c.obj").write_text("# mesh\nmtllib m.mtl\no thing\n"
                                    + "".join(f"v {r}\nvn 0 0 1\nvt 0.5 0.5\n" for r in rows3)
                                    + "f 1 2 3\nf 2/2/2 3/3/3 4/4/4\n")
    for name, normals in (("c.xyz", False), ("c.xyzn", True), ("c.pts", False),
                          ("nocount.pts", False), ("c.txt", True), ("c.obj", False)):
        p, n = load_cloud(tmp_path / name)
        np.testing.assert_array_equal(p, pts, err_msg=name)
        if normals:
            np.testing.assert_allclose(n, nrm, atol=1e-15, err_msg=name)
        else:
            assert n is None, name


def test_plyfile_written_cloud_reads_back(tmp_path):
    import plyfile

    pts, nrm = sample_cloud(30)
    rec = np.zeros(30, dtype=[("x", "f4"), ("y", "f4"), ("z", "f4"), ("normal_x", "f4"),
                              ("normal_y", "f4"), ("normal_z", "f4"), ("alpha", "u1")])
    for i, name in enumerate(("x", "y", "z")):
        rec[name] = pts[:, i]
        rec["normal_" + name] = nrm[:, i]
    for text in (True, False):
        el = plyfile.PlyElement.describe(rec, "vertex")
        plyfile.PlyData([el], text=text).write(str(tmp_path / f"c{text}.ply"))
        p, n = load_cloud(tmp_path / f"c{text}.ply")
        np.testing.assert_allclose(p, pts.astype("f4"), rtol=1e-6)
        np.testing.assert_allclose(n, nrm, atol=1e-6)


def test_load_cloud_units(tmp_path):
    pts, _ = sample_cloud(10)
    np.save(tmp_path / "m.npy", pts / 1000)
    np.testing.assert_allclose(load_cloud(tmp_path / "m.npy", units="m")[0], pts, rtol=1e-12)
    with pytest.raises(InvalidParameterError, match="units"):
        load_cloud(tmp_path / "m.npy", units="inch")


# ------------------------------------------------------------ hostile and careless

_PCD_HEAD = ("VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 3\n"
             "HEIGHT 1\nPOINTS 3\nDATA ascii\n")


@pytest.mark.parametrize("name,data,expect", [
    # a PLY count that is a digit to str.isdigit() but not to int()
    ("sq.ply", _HEAD.replace("vertex 3", "vertex \xb2").encode("latin-1") + _BODY.encode(),
     "expected 'element NAME COUNT'"),
    ("long.ply", _HEAD + _BODY + "5 5 5\n", "PLY body longer than its counts"),
    ("longbin.ply", _HEAD.replace("ascii", "binary_little_endian").encode()
     + np.zeros((4, 3), "<f4").tobytes(), "12 bytes after the declared elements"),
    ("under.ply", _HEAD + "0 0 0\n1_000 0 0\n0 1 0\n", "line 9: '1_000' is not a number"),
    ("under.csv", "x,y,z\n0,0,0\n1_000,0,0\n0,1,0\n", "line 3: '1_000' is not a number"),
    ("under1.csv", "1_000,0,0\n0,0,0\n0,1,0\n", "line 1: '1_000' is not a number"),
    ("hex.xyz", "0 0 0\n0x10 0 0\n0 1 0\n", "line 2: '0x10' is not a number"),
    ("huge.xyz", "0 0 0\n1e300 0 0\n0 1 0\n", "coordinate of magnitude 1e+300"),
    ("over.xyz", "0 0 0\n1e400 0 0\n0 1 0\n", "only 2 of the 3 points are lef"),
    ("short.xyz", "0 0 0\n1 0\n0 1 0\n", "line 2: expected 3 columns, got 2"),
    ("two.xyz", "0 0\n1 0\n0 1\n", "line 1: expected at least 3 columns, got 2"),
    ("five.xyzn", "0 0 0 0 0\n1 0 0 0 0\n0 1 0 0 1\n", "expected 6 columns, got 5"),
    ("lie.pts", "4\n0 0 0\n1 0 0\n0 1 0\n", "declares 4 points but holds 3"),
    ("neg.pts", "-3\n0 0 0\n1 0 0\n0 1 0\n", "point count '-3' is not a non-negative"),
    ("badv.obj", "v 0 0 0\nv 1 zero 0\nv 0 1 0\n", "line 2: 'zero' is not a number"),
    ("shortv.obj", "v 0 0 0\nv 1 0\nv 0 1 0\n", "line 2: a vertex needs x, y, z, got 2"),
    ("nov.obj", "f 1 2 3\n", "no vertex ('v') lines"),
    ("comp.pcd", _PCD_HEAD.replace("ascii", "binary_compressed") + "xx",
     "binary_compressed needs 8 bytes of sizes, the file holds 2"),
    ("wh.pcd", _PCD_HEAD.replace("WIDTH 3", "WIDTH 2") + _BODY, "WIDTH 2 x HEIGHT 1 != POINTS 3"),
    ("longa.pcd", _PCD_HEAD + _BODY + "1 1 1\n", "PCD body longer than its count"),
    ("shorta.pcd", _PCD_HEAD + "0 0 0\n", "truncated PCD body: 3 points declared, 1 found"),
    ("longb.pcd", _PCD_HEAD.replace("ascii", "binary").encode()
     + np.zeros((3, 3), "<f4").tobytes() + b"\0", "PCD body longer than its count"),
    ("shortb.pcd", _PCD_HEAD.replace("ascii", "binary").encode()
     + np.zeros((2, 3), "<f4").tobytes(), "the file holds 2"),
    ("nan.pcd", _PCD_HEAD + "0 0 0\nnan nan nan\n0 1 0\n", "only 2 of the 3 points are lef"),
    ("junk.pcd", _PCD_HEAD + "0 0 0\n1 _1 0\n0 1 0\n", "'_1' is not a number"),
    ("nox.pcd", _PCD_HEAD.replace("x y z", "a y z") + _BODY, "no field 'x'"),
    ("type.pcd", _PCD_HEAD.replace("F F F", "F F Q") + _BODY, "unknown TYPE 'Q'"),
    ("size.pcd", _PCD_HEAD.replace("SIZE 4 4 4", "SIZE 4 4") + _BODY, "SIZE has 2 entries"),
    ("pts.pcd", _PCD_HEAD.replace("POINTS 3", "POINTS \xb2").encode() + _BODY.encode(),
     "POINTS must be a non-negative integer"),
    ("nodata.pcd", _PCD_HEAD.replace("DATA ascii\n", ""), "no DATA line"),
    ("sizesq.pcd", _PCD_HEAD.replace("SIZE 4 4 4", "SIZE 4 4 \xb24").encode("latin-1")
     + _BODY.encode(), "unknown TYPE 'F' with SIZE"),
    ("notpcd.pcd", "hello world\n", "not a PCD file"),
])
def test_hostile_clouds(tmp_path, name, data, expect):
    f = tmp_path / name
    f.write_bytes(data if isinstance(data, bytes) else data.encode())
    assert expect in problem_of(f)


def test_npy_named_npz_and_npz_named_npy(tmp_path):
    np.save(tmp_path / "c.npy", np.eye(3))
    (tmp_path / "c.npy").rename(tmp_path / "c.npz")
    assert "a single .npy array, not an .npz archive" in problem_of(tmp_path / "c.npz")
    np.savez(tmp_path / "d.npz", points=np.eye(3))
    (tmp_path / "d.npz").rename(tmp_path / "d.npy")
    assert "an .npz archive?" in problem_of(tmp_path / "d.npy")


@pytest.mark.parametrize("name,data", [
    ("sq.ply", _HEAD.replace("vertex 3", "vertex \xb2").encode("latin-1") + _BODY.encode()),
    ("npy.npz", None),
    ("huge.csv", b"x,y,z\n0,0,0\n1e300,0,0\n0,1,1e300\n"),
    ("long.ply", (_HEAD + _BODY + "1 1 1\n").encode()),
    ("under.csv", b"x,y,z\n0,0,0\n1_000,0,0\n0,1,0\n"),
])
def test_hostile_clouds_cli_exit_1(tmp_path, capsys, name, data):
    f = tmp_path / name
    if data is None:
        np.save(tmp_path / "a.npy", np.eye(3) * 50)
        (tmp_path / "a.npy").rename(f)
    else:
        f.write_bytes(data)
    out = tmp_path / "inst.json"
    rc = main(["instance", "--points", str(f), "--tool-tip", "0,0,85", "--frame", "0",
               "-o", str(out)])
    err = capsys.readouterr().err
    assert rc == 1, err
    assert err.startswith("coverage-opt: error: ") and err.count("\n") == 1 and str(f) in err
    assert not out.exists()


def test_normals_robust_to_huge_coordinates_and_duplicates():
    rng = np.random.default_rng(4)
    xy = rng.uniform(-50, 50, (300, 2))
    pts = np.column_stack([xy, 0.3 * xy[:, 0] + 5])
    expect = estimate_normals(pts)
    # scale-free: the same normals at 1e300 times the size (no overflow, no IndexError)
    np.testing.assert_allclose(estimate_normals(pts * 1e300), expect, atol=1e-9)
    # every point three times: the same normals as the distinct cloud
    np.testing.assert_allclose(estimate_normals(np.repeat(pts, 3, axis=0)),
                               np.repeat(expect, 3, axis=0), atol=1e-9)
    # all identical: +Z for every point, and a size where a quadratic search would crawl
    same = estimate_normals(np.ones((50_000, 3)))
    assert same.shape == (50_000, 3) and np.all(same == [0.0, 0.0, 1.0])
    # two distinct points only: unit normals, n_z >= 0
    two = estimate_normals(np.repeat([[0, 0, 0.0], [1, 0, 0]], 5, axis=0))
    np.testing.assert_allclose(np.linalg.norm(two, axis=1), 1.0)
    assert np.all(two[:, 2] >= 0)


# ---------------------------------------------------------------------------- units

def test_units_check_on_instance(tmp_path, capsys):
    metres = _abdomen_cloud() / 1000.0
    f = write_ply(tmp_path / "m.ply", metres, fmt="binary_little_endian")
    args = ["instance", "--points", str(f), "--tool-tip", "0,0,0.085", "--frame", "0"]
    rc = main(args + ["-o", str(tmp_path / "a.json")])
    err = capsys.readouterr().err
    assert rc == 1 and "probably in metres; give --units m" in err and str(f) in err
    assert not (tmp_path / "a.json").exists()
    for units in ("m", "auto"):
        rc = main(args + ["--units", units, "-o", str(tmp_path / f"{units}.json")])
        assert rc == 0, capsys.readouterr().err
    capsys.readouterr()
    from coverage_opt.io import load_instance
    from coverage_opt.model import evaluate

    a = load_instance(tmp_path / "m.json")
    b = load_instance(tmp_path / "auto.json")
    np.testing.assert_array_equal(a.coverage, b.coverage)
    assert evaluate(a, np.zeros(6, dtype=int)).objective > 0
    # --units mm insists: the tiny cloud is taken as millimetres
    rc = main(args + ["--units", "mm", "-o", str(tmp_path / "mm.json")])
    assert rc == 0
    huge = tmp_path / "um.npy"
    np.save(huge, _abdomen_cloud() * 1000.0)
    rc = main(["instance", "--points", str(huge), "--tool-tip", "0,0,85", "--frame", "0"])
    assert rc == 1 and "micrometres" in capsys.readouterr().err


def _valid_files():
    pts, nrm = sample_cloud(5)
    rows3 = "\n".join(" ".join(map(repr, map(float, r))) for r in pts) + "\n"
    rows6 = "\n".join(" ".join(map(repr, map(float, r))) for r in np.hstack([pts, nrm]))
    ply = _HEAD + _BODY
    import io

    npy, npz = io.BytesIO(), io.BytesIO()
    np.save(npy, np.hstack([pts, nrm]))
    np.savez_compressed(npz, points=pts, normals=nrm)
    return {
        ".npy": npy.getvalue(),
        ".npz": npz.getvalue(),
        ".ply": ply.encode(),
        ".pcd": (_PCD_HEAD + _BODY).encode(),
        ".csv": ("x,y,z\n" + rows3.replace(" ", ",")).encode(),
        ".txt": rows3.encode(),
        ".xyz": rows3.encode(),
        ".xyzn": rows6.encode(),
        ".pts": ("5\n" + rows3).encode(),
        ".obj": "".join(f"v {r}\n" for r in rows3.splitlines()).encode(),
    }


_VALID = _valid_files()


@settings(max_examples=150, deadline=None)
@given(ext=st.sampled_from(sorted(_VALID)), data=st.data())
def test_mutated_files_never_raise_anything_but_a_file_error(tmp_path_factory, ext, data):
    """Random edits of valid files (bytes replaced, inserted, deleted, lines dropped):
    the reader returns a cloud or raises InvalidFileError, nothing else."""
    raw = bytearray(_VALID[ext])
    for _ in range(data.draw(st.integers(1, 4))):
        op = data.draw(st.sampled_from(["replace", "insert", "delete", "cut"]))
        pos = data.draw(st.integers(0, max(len(raw) - 1, 0)))
        if op == "replace" and raw:
            raw[pos] = data.draw(st.integers(0, 255))
        elif op == "insert":
            raw[pos:pos] = data.draw(st.sampled_from(
                [b"\n", b" ", b",", b"_", b"nan", b"1e999", b"\xb2", b"-", b"\x00", b"0x1"]))
        elif op == "delete" and raw:
            del raw[pos]
        else:
            raw = raw[:pos]
    f = tmp_path_factory.mktemp("mut") / f"c{ext}"
    f.write_bytes(bytes(raw))
    try:
        p, n = load_cloud(f)
    except InvalidFileError as exc:
        assert "\n" not in str(exc) and str(exc).startswith(str(f))
        return
    assert p.ndim == 2 and p.shape[1] == 3 and np.all(np.isfinite(p))
    assert n is None or n.shape == p.shape
