"""Depth and RGB-D recordings: intrinsics, depth files, poses, dataset layouts, and the
command line from those files to a scene, a goal and exported poses.

Every input is written with the tool a user would: Open3D (intrinsics JSON, the
back-projection reference), OpenCV (16-bit PNG, float TIFF, FileStorage YAML),
imageio, tifffile and numpy; the dataset layouts by their public descriptions, on
small images (nothing is downloaded).
"""

import json
import time

import cv2
import imageio.v3 as iio
import numpy as np
import open3d as o3d
import pytest
import tifffile

from coverage_opt.cli import main
from coverage_opt.errors import InvalidFileError, InvalidParameterError
from problems.depth import (
    LAYOUTS,
    Intrinsics,
    back_project,
    llff_poses,
    open_recording,
    read_depth,
    read_intrinsics,
    read_opencv_yaml,
    read_pose_file,
    scene_from_depth,
)
from problems.depth.poses import LLFF_TO_OPENCV, quaternion_matrix
from problems.depth.scene import MAX_PIXELS, TISSUE_Z
from problems.scenes import load_scene

W, H = 80, 64
K = Intrinsics(70.0, 72.0, 39.5, 31.5, W, H)
N_FRAMES = 3
# float32 round-off of Open3D's arithmetic, relative
F32 = 4 * float(np.finfo(np.float32).eps)


def _depth_mm(f: int) -> np.ndarray:
    """A dome 68 mm from the camera, its top 60 mm, moving 0.5 mm a frame; (H, W) mm."""
    v, u = np.mgrid[0:H, 0:W]
    return 68.0 - 8.0 * np.exp(-((u - 40) ** 2 + (v - 32) ** 2) / 600.0) + 0.5 * f


def _png16(path, depth_mm, writer="imageio"):
    a = np.round(depth_mm).astype(np.uint16)
    if writer == "cv2":
        assert cv2.imwrite(str(path), a)
    else:
        iio.imwrite(path, a)
    return a


def _rgb(path, h=H, w=W):
    iio.imwrite(path, np.full((h, w, 3), 120, np.uint8))


def _write_k_txt(path, k=K, projection=False):
    m = k.matrix()
    if projection:
        m = np.hstack([m, np.zeros((3, 1))])
    np.savetxt(path, m)


def _recording(tmp_path, n=N_FRAMES, writer="imageio"):
    d = tmp_path / "depth"
    d.mkdir()
    for f in range(n):
        _png16(d / f"frame_{f}.png", _depth_mm(f), writer)
    kf = tmp_path / "K.txt"
    _write_k_txt(kf)
    return d, kf


# ---------------------------------------------------------------- intrinsics


@pytest.mark.fast
def test_intrinsics_from_open3d_json(tmp_path):
    f = tmp_path / "intrinsic.json"
    o3d.io.write_pinhole_camera_intrinsic(
        str(f), o3d.camera.PinholeCameraIntrinsic(W, H, 70.0, 72.0, 39.5, 31.5))
    assert read_intrinsics(f) == K
    # the matrix is column-major: the reader agrees with Open3D's own reader
    back = o3d.io.read_pinhole_camera_intrinsic(str(f))
    assert np.array_equal(back.intrinsic_matrix, read_intrinsics(f).matrix())


@pytest.mark.fast
def test_intrinsics_from_ros_camera_info_yaml(tmp_path):
    calib = tmp_path / "camera.yaml"  # camera_calibration's format
    calib.write_text(f"image_width: {W}\nimage_height: {H}\ncamera_name: endoscope\n"
                     "camera_matrix:\n  rows: 3\n  cols: 3\n  data: [70, 0, 39.5, 0, 72, 31.5, "
                     "0, 0, 1]\ndistortion_model: plumb_bob\ndistortion_coefficients:\n"
                     "  rows: 1\n  cols: 5\n  data: [0.1, 0, 0, 0, 0]\n"
                     "rectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1,0,0,0,1,0,0,0,1]\n"
                     "projection_matrix:\n  rows: 3\n  cols: 4\n  data: [70,0,39.5,0,0,72,31.5,"
                     "0,0,0,1,0]\n")
    assert read_intrinsics(calib) == K
    ros1 = tmp_path / "info1.yaml"  # `rostopic echo -n1 camera_info`
    ros1.write_text(f"header:\n  seq: 1\n  frame_id: cam\nheight: {H}\nwidth: {W}\n"
                    "distortion_model: plumb_bob\nD: [0.0, 0.0, 0.0, 0.0, 0.0]\n"
                    "K: [70.0, 0.0, 39.5, 0.0, 72.0, 31.5, 0.0, 0.0, 1.0]\n---\n")
    assert read_intrinsics(ros1) == K
    ros2 = tmp_path / "info2.yml"  # `ros2 topic echo --once`, lower-case fields
    ros2.write_text(f"height: {H}\nwidth: {W}\nd: []\n"
                    "k:\n- 70.0\n- 0.0\n- 39.5\n- 0.0\n- 72.0\n- 31.5\n- 0.0\n- 0.0\n- 1.0\n")
    assert read_intrinsics(ros2) == K


@pytest.mark.fast
def test_intrinsics_from_opencv_filestorage_yaml(tmp_path):
    f = tmp_path / "endoscope_calibration.yaml"
    fs = cv2.FileStorage(str(f), cv2.FILE_STORAGE_WRITE)
    fs.write("R", np.eye(3))
    fs.write("T", np.array([[-4.2], [0.0], [0.0]]))
    fs.write("M1", K.matrix())
    fs.write("D1", np.array([[0.1, -0.2, 0.0, 0.0, 0.05]]))
    fs.write("M2", K.matrix())
    fs.write("D2", np.zeros((1, 5)))
    fs.release()
    assert f.read_text().startswith("%YAML") and "!!opencv-matrix" in f.read_text()
    doc = read_opencv_yaml(f)
    assert doc["T"].shape == (3, 1) and doc["D1"].shape == (1, 5)
    k = read_intrinsics(f)
    assert k == Intrinsics(70.0, 72.0, 39.5, 31.5, None, None)  # no size in the file


@pytest.mark.fast
@pytest.mark.parametrize("line,expect", [
    (f"1 PINHOLE {W} {H} 70 72 40 32", K),
    (f"1 SIMPLE_PINHOLE {W} {H} 70 40 32", Intrinsics(70.0, 70.0, 39.5, 31.5, W, H)),
    (f"1 OPENCV {W} {H} 70 72 40 32 0.1 -0.05 0.001 0", K),  # distortion ignored
])
def test_intrinsics_from_colmap_cameras_txt(tmp_path, line, expect):
    f = tmp_path / "cameras.txt"
    f.write_text("# Camera list with one line of data per camera:\n"
                 "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n# Number of cameras: 1\n"
                 f"{line}\n")
    assert read_intrinsics(f) == expect  # COLMAP's pixel centres are at +0.5


@pytest.mark.fast
def test_intrinsics_from_a_plain_matrix(tmp_path):
    _write_k_txt(tmp_path / "k.txt")
    _write_k_txt(tmp_path / "p.txt", projection=True)  # Hamlyn's 3 x 4 form
    np.save(tmp_path / "k.npy", K.matrix())
    (tmp_path / "four.txt").write_text("70 72 39.5 31.5\n")
    (tmp_path / "k.csv").write_text("[70, 0, 39.5],\n[0, 72, 31.5],\n[0, 0, 1]\n")
    for name in ("k.txt", "p.txt", "k.npy", "four.txt", "k.csv"):
        assert read_intrinsics(tmp_path / name) == Intrinsics(70.0, 72.0, 39.5, 31.5)


@pytest.mark.fast
@pytest.mark.parametrize("name,text,expect", [
    ("cameras.txt", "1 SIMPLE_RADIAL 80 64 70 40 32 0.1\n", "model SIMPLE_RADIAL is not read"),
    ("cameras.txt", "1 PINHOLE 80 64 70 72 40\n", "PINHOLE has 4 parameters, got 3"),
    ("cameras.txt", "1 PINHOLE 80 64 70 72 40 32\n2 PINHOLE 80 64 71 72 40 32\n",
     "holds 2 different cameras"),
    ("k.txt", "70 1 39.5\n0 72 31.5\n0 0 1\n", "not of the pinhole form"),
    ("k.txt", "70 0 39.5\n0 72 31.5\n", "got 6 numbers"),
    ("k.txt", "-70 0 39.5\n0 72 31.5\n0 0 1\n", "focal lengths must be positive"),
    ("k.yaml", "image_width: 80\n", "no camera matrix"),
    ("k.json", "{\"width\": 80}", "expected an Open3D PinholeCameraIntrinsic"),
    ("k.xml", "<x/>", "unknown intrinsics extension"),
])
def test_intrinsics_refusals(tmp_path, name, text, expect):
    f = tmp_path / name
    f.write_text(text)
    with pytest.raises(InvalidFileError, match=expect) as exc:
        read_intrinsics(f)
    assert str(f) in str(exc.value) and "\n" not in str(exc.value)


# ---------------------------------------------------------------- depth files


@pytest.mark.fast
def test_depth_files_as_png_tiff_and_npy_read_alike(tmp_path):
    mm = _depth_mm(0)
    a = _png16(tmp_path / "a.png", mm)
    _png16(tmp_path / "b.png", mm, "cv2")
    tifffile.imwrite(tmp_path / "c.tif", (a / 1000.0).astype(np.float32))  # metres
    assert cv2.imwrite(str(tmp_path / "d.tiff"), (a / 1000.0).astype(np.float32))
    np.save(tmp_path / "e.npy", a / 1000.0)
    assert read_depth(tmp_path / "a.png").dtype == np.uint16
    assert np.array_equal(read_depth(tmp_path / "a.png"), a)
    assert np.array_equal(read_depth(tmp_path / "b.png"), a)
    for name in ("c.tif", "d.tiff", "e.npy"):
        assert np.allclose(read_depth(tmp_path / name), a / 1000.0, rtol=F32), name
    iio.imwrite(tmp_path / "rgb.png", np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(InvalidFileError, match="a colour PNG is no depth image"):
        read_depth(tmp_path / "rgb.png")


@pytest.mark.fast
def test_a_plane_at_known_depth_comes_back_at_its_coordinates():
    z = np.full((H, W), 0.05)  # 50 mm
    pts = back_project(z, K)
    v, u = np.mgrid[0:H, 0:W]
    assert np.allclose(pts[:, 2], 0.05)
    assert np.allclose(pts[:, 0], (u.ravel() - K.cx) * 0.05 / K.fx)
    assert np.allclose(pts[:, 1], (v.ravel() - K.cy) * 0.05 / K.fy)
    # the principal point is on the optical axis; the top-left pixel up and to the left
    centre = np.argmin(np.abs(u.ravel() - 39) + np.abs(v.ravel() - 31))
    assert abs(pts[centre, 0]) < 0.001 and abs(pts[centre, 1]) < 0.001
    assert pts[0, 0] < 0 and pts[0, 1] < 0


@pytest.mark.fast
def test_back_projection_matches_open3d(tmp_path):
    raw = _png16(tmp_path / "d.png", _depth_mm(0))
    raw[5:9, 10:20] = 0  # no measurement
    o3k = o3d.camera.PinholeCameraIntrinsic(W, H, K.fx, K.fy, K.cx, K.cy)
    ref = o3d.geometry.PointCloud.create_from_depth_image(
        o3d.geometry.Image(raw), o3k, depth_scale=1000.0, depth_trunc=1000.0)
    ours = back_project(raw / 1000.0, K)
    assert len(ours) == len(ref.points) == H * W - 40
    assert np.allclose(ours, np.asarray(ref.points), rtol=F32, atol=0.0)


@pytest.mark.fast
def test_invalid_depth_is_dropped_and_counted(tmp_path):
    d = tmp_path / "d"
    d.mkdir()
    for f in range(2):
        z = _depth_mm(f) / 1000.0
        z[0, :3] = [0.0, np.nan, np.inf]
        z[1, 0] = -0.01
        np.save(d / f"{f}.npy", z)
    s = scene_from_depth(d, intrinsics=K, points=300)
    assert s.metadata["dropped_per_frame"] == [4, 4] and s.metadata["dropped"] == 8
    assert s.metadata["units"] == "m"
    assert s.metadata["counts"] == [H * W - 4] * 2
    assert np.all(np.isfinite(s.points))


# ---------------------------------------------------------------- placement and poses


def _tilted_plane(f):
    """Camera f's pose (frame 0's optical frame as the world, mm) and its depth (mm) of
    the plane z = 60 mm of that world: tilted about x, moved."""
    a = 0.08 * f
    pose = np.eye(4)
    pose[:3, :3] = [[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]]
    pose[:3, 3] = [3.0 * f, -2.0 * f, 1.5 * f]
    v, u = np.mgrid[0:H, 0:W]
    rays = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones_like(u, float)], -1)
    rz = rays @ pose[2, :3]
    return pose, (60.0 - pose[2, 3]) / rz


@pytest.mark.fast
def test_without_poses_the_default_endoscope_looks_down_at_the_tissue(tmp_path):
    d, kf = _recording(tmp_path)
    s = scene_from_depth(d, intrinsics=kf, points=500)
    assert s.metadata["units"] == "mm" and s.metadata["poses"] is None
    z = s.points[0, :, 2]
    assert abs(np.median(z) - TISSUE_Z) < 1.0 and 0 < z.min() and z.max() < 140
    # the default endoscope, recorded: frame 0's optical axis points down (-Z)
    t0 = np.array(s.metadata["endoscope_to_world"])
    assert np.allclose(t0[:3, 2], [0, 0, -1]) and np.allclose(t0[:3, 0], [1, 0, 0])
    # the dome rises toward the cameras (+Z), and its normals face them
    assert np.all(s.normals[:, :, 2] > 0)
    top = np.argmax(s.points[0, :, 2])
    assert np.hypot(*s.points[0, top, :2]) < 10.0
    # image right is +x, image down is -y
    raw = np.zeros((H, W))
    raw[10, 70] = 0.06  # right of centre, above it
    raw[11, 70] = raw[10, 71] = raw[11, 71] = 0.06
    np.save(tmp_path / "one.npy", raw)
    (tmp_path / "one").mkdir()
    (tmp_path / "one.npy").rename(tmp_path / "one" / "f.npy")
    s1 = scene_from_depth(tmp_path / "one", intrinsics=K)
    assert s1.points[0, 0, 0] > 0 and s1.points[0, 0, 1] > 0


@pytest.mark.fast
@pytest.mark.parametrize("form", ["4x4", "3x4", "tum", "npy"])
def test_poses_move_every_frame_into_the_first_frames_world(tmp_path, form):
    d = tmp_path / "depth"
    d.mkdir()
    rows = []
    poses = []
    for f in range(N_FRAMES):
        pose, z = _tilted_plane(f)
        np.save(d / f"{f}.npy", z / 1000.0)  # metres
        poses.append(pose)
        m = pose.copy()
        m[:3, 3] /= 1000.0  # poses in metres, like the depth
        if form == "4x4":
            rows.append(" ".join(map(repr, m.ravel().tolist())))
        elif form == "3x4":
            rows.append(",".join(map(repr, m[:3].ravel().tolist())))
        elif form == "tum":
            r = m[:3, :3]
            qw = np.sqrt(1 + np.trace(r)) / 2
            q = [(r[2, 1] - r[1, 2]) / (4 * qw), (r[0, 2] - r[2, 0]) / (4 * qw),
                 (r[1, 0] - r[0, 1]) / (4 * qw), qw]
            assert np.allclose(quaternion_matrix(q), r)
            rows.append(" ".join(map(repr, [0.1 * f, *m[:3, 3].tolist(), *map(float, q)])))
    pf = tmp_path / ("poses.npy" if form == "npy" else "poses.txt")
    if form == "npy":
        arr = np.array(poses)
        arr[:, :3, 3] /= 1000.0
        np.save(pf, arr)
    else:
        pf.write_text("# poses\n" + "\n".join(rows) + "\n")
    s = scene_from_depth(d, intrinsics=K, poses=pf, points=400)
    # the plane z = 60 mm of the first camera's frame lands flat at TISSUE_Z
    assert np.allclose(s.points[:, :, 2], TISSUE_Z)
    # without the poses the tilted frames are no plane
    s0 = scene_from_depth(d, intrinsics=K, points=400)
    assert np.ptp(s0.points[2, :, 2]) > 5.0


@pytest.mark.fast
def test_world_replaces_the_default_endoscope(tmp_path):
    d = tmp_path / "depth"
    d.mkdir()
    arr = []
    for f in range(N_FRAMES):
        pose, z = _tilted_plane(f)
        np.save(d / f"{f}.npy", z)
        arr.append(pose)
    np.save(tmp_path / "poses.npy", np.array(arr))
    flip = np.diag([1.0, -1.0, -1.0, 1.0])  # the poses' world, turned to face +Z
    s = scene_from_depth(d, intrinsics=K, depth_scale=1000.0, poses=tmp_path / "poses.npy",
                         pose_units="mm", world=flip, points=300)
    assert np.allclose(s.points[:, :, 2], -60.0)  # the plane z = 60 of the poses' world
    assert np.allclose(s.metadata["endoscope_to_world"], flip)
    with pytest.raises(InvalidParameterError, match="world must be a finite 4 x 4"):
        scene_from_depth(d, intrinsics=K, world=np.eye(3))


@pytest.mark.fast
@pytest.mark.parametrize("text,expect", [
    ("1 0 0 0 0 1 0 0 0 0 1 0\n", "holds 1 poses, but the recording has 3 frames"),
    ("1 0 0 0 0 1 0 0 0 0 1\n" * 3, "11 numbers; a pose line holds 16"),
    ("2 0 0 0 0 1 0 0 0 0 1 0\n" * 3, "not a rotation"),
    ("1 0 0 0 0 1 0 0 0 0 1 0\n" * 2 + "1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n",
     "16 numbers, but the lines before hold 12"),
])
def test_pose_file_refusals(tmp_path, text, expect):
    f = tmp_path / "poses.txt"
    f.write_text(text)
    with pytest.raises(InvalidFileError, match=expect):
        read_pose_file(f, 3)


# ---------------------------------------------------------------- dataset layouts


def _hamlyn(root, n=N_FRAMES):
    (root / "depth01").mkdir(parents=True)
    (root / "image01").mkdir()
    for f in range(n):
        _png16(root / "depth01" / f"{f:010d}.png", _depth_mm(f), "cv2")
        _rgb(root / "image01" / f"{f:010d}.jpg")
    _write_k_txt(root / "intrinsics.txt", projection=True)
    return root


def _scared(root, n=N_FRAMES):
    (root / "data" / "scene_points").mkdir(parents=True)
    (root / "data" / "frame_data").mkdir()
    (root / "data" / "left").mkdir()
    for f in range(n):
        pose, z = _tilted_plane(f)
        pts = back_project(z, K).reshape(H, W, 3).astype(np.float32)  # mm
        pts[:4, :4] = 0  # unknown
        tifffile.imwrite(root / "data" / "scene_points" / f"scene_points{f:06d}.tiff", pts,
                         photometric="minisblack", planarconfig="contig")
        (root / "data" / "frame_data" / f"frame_data{f:06d}.json").write_text(json.dumps(
            {"camera-calibration": {"KL": K.matrix().tolist()},
             "camera-pose": pose.tolist(), "timestamp": f}))
        _rgb(root / "data" / "left" / f"{f:06d}.png")
    fs = cv2.FileStorage(str(root / "endoscope_calibration.yaml"), cv2.FILE_STORAGE_WRITE)
    for name, m in (("R", np.eye(3)), ("T", np.array([[-4.1], [0], [0]])), ("M1", K.matrix()),
                    ("D1", np.zeros((1, 5))), ("M2", K.matrix()), ("D2", np.zeros((1, 5)))):
        fs.write(name, m)
    fs.release()
    return root


def _endonerf(root, n=N_FRAMES):
    for sub in ("images", "depth", "masks"):
        (root / sub).mkdir(parents=True)
    rows = []
    for f in range(n):
        pose, z = _tilted_plane(f)
        _png16(root / "depth" / f"frame-{f:06d}.depth.png", z, "cv2")
        _rgb(root / "images" / f"frame-{f:06d}.color.png")
        mask = np.zeros((H, W), np.uint8)
        mask[40:, 60:] = 255  # the tool, bottom right
        iio.imwrite(root / "masks" / f"frame-{f:06d}.mask.png", mask)
        # LLFF: columns down, right, backwards; then the centre, then h, w, focal
        r = pose[:3, :3]
        llff = np.column_stack([r[:, 1], r[:, 0], -r[:, 2], pose[:3, 3], [H, W, K.fx]])
        rows.append(np.concatenate([llff.ravel(), [40.0, 80.0]]))
    np.save(root / "poses_bounds.npy", np.array(rows))
    return root


def _stereomis(root, n=N_FRAMES):
    (root / "depth").mkdir(parents=True)
    (root / "video_frames").mkdir()
    lines = []
    for f in range(n):
        pose, z = _tilted_plane(f)
        _png16(root / "depth" / f"{f:06d}.png", z)
        _rgb(root / "video_frames" / f"{f:06d}l.png")
        _rgb(root / "video_frames" / f"{f:06d}r.png")
        r = pose[:3, :3]
        qw = np.sqrt(1 + np.trace(r)) / 2
        q = [(r[2, 1] - r[1, 2]) / (4 * qw), (r[0, 2] - r[2, 0]) / (4 * qw),
             (r[1, 0] - r[0, 1]) / (4 * qw), qw]
        lines.append(" ".join(map(repr, [float(f), *(pose[:3, 3] / 1000.0).tolist(),
                                          *map(float, q)])))
    (root / "groundtruth.txt").write_text("# timestamp tx ty tz qx qy qz qw\n"
                                          + "\n".join(lines) + "\n")
    (root / "StereoCalibration.ini").write_text(
        "[StereoLeft]\nres_x=80\nres_y=64\nfc_x=70\nfc_y=72\ncc_x=39.5\ncc_y=31.5\n"
        "kc_0=0.1\nkc_1=0\n\n[StereoRight]\nres_x=80\nres_y=64\nfc_x=71\nfc_y=71\n"
        "cc_x=40\ncc_y=32\n\n[StereoExtrinsic]\nT_0=-4.2\nT_1=0\nT_2=0\n")
    return root


WRITERS = {"hamlyn": _hamlyn, "scared": _scared, "endonerf": _endonerf,
           "stereomis": _stereomis}


def test_the_command_line_offers_every_layout():
    from coverage_opt.cli.core import DEPTH_LAYOUTS

    assert tuple(LAYOUTS) == DEPTH_LAYOUTS == tuple(WRITERS)


@pytest.mark.fast
@pytest.mark.parametrize("layout", list(WRITERS))
def test_layout(tmp_path, layout):
    root = WRITERS[layout](tmp_path / layout)
    rec = open_recording(root, layout=layout)
    assert len(rec.frames) == N_FRAMES and all(fr.rgb is not None for fr in rec.frames)
    s = scene_from_depth(root, layout=layout, points=400)
    meta = s.metadata
    assert meta["layout"] == layout and meta["image_size"] == [W, H]
    assert meta["units"] == ("m" if layout == "stereomis" else "mm")
    assert meta["intrinsics"]["fx"] == K.fx
    if layout == "hamlyn":  # no poses: the dome under the default endoscope
        assert abs(np.median(s.points[0, :, 2]) - TISSUE_Z) < 1.0
    else:  # the tilted, moving camera's plane is flat in every frame (PNG: mm rounding)
        tol = 0.01 if layout == "scared" else 1.0
        assert np.allclose(s.points[:, :, 2], TISSUE_Z, atol=tol), layout
    if layout == "scared":
        assert meta["kind"] == "pointmap" and meta["dropped_per_frame"] == [16] * N_FRAMES
    if layout == "endonerf":
        assert meta["masked_per_frame"] == [24 * 20] * N_FRAMES


@pytest.mark.fast
def test_llff_axes_convert_to_opencv(tmp_path):
    root = _endonerf(tmp_path / "e")
    poses, k, bounds = llff_poses(root / "poses_bounds.npy")
    for f in range(N_FRAMES):
        assert np.allclose(poses[f], _tilted_plane(f)[0])
    assert k == Intrinsics(K.fx, K.fx, W / 2, H / 2, W, H) and bounds[0].tolist() == [40, 80]
    assert np.allclose(LLFF_TO_OPENCV @ LLFF_TO_OPENCV, np.eye(3))


# ---------------------------------------------------------------- the command line


def _cli_ok(capsys, argv):
    rc = main(argv)
    out = capsys.readouterr()
    assert rc == 0, out.err
    return out.out


@pytest.mark.fast
def test_cli_depth_to_scene_goal_and_exported_poses(tmp_path, capsys):
    d, kf = _recording(tmp_path, writer="cv2")
    rgb = tmp_path / "rgb"
    rgb.mkdir()
    for f in range(N_FRAMES):
        _rgb(rgb / f"c{f}.png")
    scene = tmp_path / "s.npz"
    out = _cli_ok(capsys, ["scene", "--depth", str(d), "--intrinsics", str(kf), "--rgb",
                           str(rgb), "--points", "600", "-o", str(scene)])
    assert "scene from 3 depth frames (80x64 px, step 1, mm" in out
    s = load_scene(scene)
    assert s.points.shape == (N_FRAMES, 600, 3) and s.metadata["rgb"][0].endswith("c0.png")
    goal = tmp_path / "g.json"
    _cli_ok(capsys, ["goal", "--scene", str(scene), "--frame", "0", "--solver", "greedy",
                     "-o", str(goal)])
    assert json.loads(goal.read_text())["objective"] > 0  # the tissue is seen
    exp = tmp_path / "o3d.json"
    _cli_ok(capsys, ["export-poses", str(goal), "--format", "open3d", "-o", str(exp)])
    traj = o3d.io.read_pinhole_camera_trajectory(str(exp))
    assert len(traj.parameters) == 6


@pytest.mark.fast
@pytest.mark.parametrize("layout", list(WRITERS))
def test_cli_layout_to_goal(tmp_path, capsys, layout):
    root = WRITERS[layout](tmp_path / layout)
    scene = tmp_path / "s.npz"
    _cli_ok(capsys, ["scene", "--depth", str(root), "--layout", layout, "--points", "400",
                     "-o", str(scene)])
    goal = tmp_path / "g.json"
    _cli_ok(capsys, ["goal", "--scene", str(scene), "--frame", "1", "--solver", "greedy",
                     "-o", str(goal)])
    assert json.loads(goal.read_text())["objective"] > 0
    _cli_ok(capsys, ["export-poses", str(goal), "--format", "open3d", "-o",
                     str(tmp_path / "o.json")])


def _bad_inputs(tmp_path, case):
    d, kf = _recording(tmp_path)
    args = ["--depth", str(d), "--intrinsics", str(kf)]
    if case == "no intrinsics":
        return ["--depth", str(d)], "depth images need intrinsics: give --intrinsics"
    if case == "size":
        _write_k_txt(kf)
        o3d.io.write_pinhole_camera_intrinsic(
            str(tmp_path / "k.json"), o3d.camera.PinholeCameraIntrinsic(640, 480, 500, 500,
                                                                        320, 240))
        return (["--depth", str(d), "--intrinsics", str(tmp_path / "k.json")],
                "the depth image is 80 x 64 pixels, but the intrinsics")
    if case == "layout":
        return args + ["--layout", "kitti"], "invalid choice: 'kitti'"
    if case == "empty":
        (tmp_path / "empty").mkdir()
        return ["--depth", str(tmp_path / "empty"), "--intrinsics", str(kf)], "no depth files"
    if case == "rgb count":
        (tmp_path / "rgb").mkdir()
        _rgb(tmp_path / "rgb" / "a.png")
        return args + ["--rgb", str(tmp_path / "rgb")], "holds 1 colour images, but the " \
                                                        "recording has 3 depth frames"
    if case == "rgb size":
        (tmp_path / "rgb").mkdir()
        for f in range(N_FRAMES):
            _rgb(tmp_path / "rgb" / f"{f}.png", 32, 32)
        return args + ["--rgb", str(tmp_path / "rgb")], "the colour image is 32 x 32 pixels"
    if case == "pose rows":
        (tmp_path / "p.txt").write_text("1 0 0 0 0 1 0 0 0 0 1 0\n" * 2)
        return args + ["--poses", str(tmp_path / "p.txt")], "holds 2 poses, but the " \
                                                            "recording has 3 frames"
    if case == "scale":
        return args + ["--depth-scale", "0.001"], "the depth scale 0.001 (raw units per " \
                                                  "metre) is likely wrong; give --depth-scale"
    if case == "units":
        return args + ["--units", "m"], "--units goes with --clouds"
    if case == "rgb alone":
        return ["--rgb", str(d)], "--rgb goes with --depth"
    if case == "both":
        return args + ["--clouds", str(d)], "not allowed with argument"
    if case == "no layout files":
        return ["--depth", str(d), "--layout", "hamlyn"], "no depth folder (depth01 or depth)"
    raise AssertionError(case)


@pytest.mark.fast
@pytest.mark.parametrize("case", ["no intrinsics", "size", "layout", "empty", "rgb count",
                                  "rgb size", "pose rows", "scale", "units", "rgb alone",
                                  "both", "no layout files"])
def test_cli_depth_refusals(tmp_path, capsys, case):
    argv, expect = _bad_inputs(tmp_path, case)
    out = tmp_path / "s.npz"
    try:
        rc = main(["scene", *argv, "-o", str(out)])
    except SystemExit as exc:  # argparse's refusals: one line, exit 2
        rc = exc.code
    err = capsys.readouterr().err
    assert rc != 0 and expect in err and err.count("\n") == 1, err
    assert "Traceback" not in err and not out.exists()


def test_python_refuses_an_unknown_layout(tmp_path):
    with pytest.raises(InvalidParameterError, match="unknown layout 'kitti'"):
        scene_from_depth(tmp_path, layout="kitti")


def test_a_large_frame_is_read_every_few_pixels(tmp_path):
    """1280 x 1024 frames (1.3 million pixels): subsampled to at most MAX_PIXELS before
    the normal estimate (which takes about 14 s on the full frame)."""
    d = tmp_path / "big"
    d.mkdir()
    v, u = np.mgrid[0:1024, 0:1280]
    for f in range(3):
        z = 80 + 10 * np.exp(-((u - 640) ** 2 + (v - 512) ** 2) / 1e5) + f
        _png16(d / f"{f}.png", z, "cv2")
    k = Intrinsics(1000.0, 1000.0, 639.5, 511.5, 1280, 1024)
    t = time.perf_counter()
    s = scene_from_depth(d, intrinsics=k, points=5000)
    took = time.perf_counter() - t
    assert s.metadata["pixel_step"] == 5 and s.metadata["counts"][0] <= MAX_PIXELS
    assert s.points.shape == (3, 5000, 3)
    print(f"3 frames of 1280x1024 depth -> scene of 5000 points a frame: {took:.2f} s")
