"""The pinhole camera: visibility against independent projections (by hand and by
Open3D), its file, the commands that take ``--camera`` and the exports that use it."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coverage_opt.cli import main
from coverage_opt.errors import InvalidFileError, InvalidParameterError
from coverage_opt.geometry import (
    CameraModel,
    PinholeCamera,
    camera_to_world,
    image_axes,
    optical_axis,
    rotation_matrix,
)
from coverage_opt.io import camera_from_dict, camera_to_dict, load_camera, save_camera
from coverage_opt.io.export_poses import OPTICAL_FLIP, export_poses
from coverage_opt.scoring import coverage_matrix, point_factors, visibility_terms
from coverage_opt.scoring.coverage import coverage_rows

pytestmark = pytest.mark.fast

HD = PinholeCamera(fx=512.0, fy=512.0, cx=639.5, cy=359.5, width=1280, height=720)
ODD = PinholeCamera(fx=300.0, fy=340.0, cx=300.0, cy=250.0, width=640, height=480,
                    near=50.0, far=400.0)


def _cloud(n=4000, seed=0):
    rng = np.random.default_rng(seed)
    p = rng.uniform([-180, -180, 0], [180, 180, 140], (n, 3))
    nr = rng.normal(size=(n, 3))
    nr[:, 2] = np.abs(nr[:, 2]) + 0.2
    return p, nr / np.linalg.norm(nr, axis=1, keepdims=True)


def _poses(seed=1, n=6):
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-120, 120, (n, 2)), rng.uniform(250, 290, n),
                            rng.uniform(-0.6, 0.6, (n, 2))])


def _reference_visible(cam, pose, points, normals):
    """Visibility by the textbook route: world -> optical frame by the pose's matrix,
    then the pinhole projection in pixels."""
    m = camera_to_world(pose)
    r_opt = m[:3, :3] @ OPTICAL_FLIP  # columns: right, down, forward
    q = (points - m[:3, 3]) @ r_opt
    uv, inside = cam.project(q)
    faces = np.einsum("pk,pk->p", m[:3, 3] - points, normals) > 0
    return inside & faces, uv, q[:, 2]


def test_camera_checks_and_derived_fov():
    assert HD.model == "pinhole" and CameraModel().model == "cone"
    assert isinstance(HD, CameraModel) and HD != CameraModel()
    # the farthest corner: atan(hypot(640, 360) / 512)
    assert HD.fov_half == pytest.approx(np.arctan(np.hypot(640.0, 360.0) / 512.0))
    np.testing.assert_array_equal(HD.matrix(), [[512, 0, 639.5], [0, 512, 359.5], [0, 0, 1]])
    for bad, msg in [(dict(fx=-1.0), "fx must be > 0"), (dict(width=0), "width must be"),
                     (dict(height=2.5), "height must be"), (dict(cx=float("nan")), "cx"),
                     (dict(near=700.0), "near < far")]:
        kw = dict(fx=500.0, fy=500.0, cx=1.0, cy=1.0, width=4, height=4) | bad
        with pytest.raises(InvalidParameterError, match=msg):
            PinholeCamera(**kw)
    with pytest.raises(TypeError):
        PinholeCamera(fx=1.0, fy=1.0, cx=0.0, cy=0.0, width=2, height=2, fov_half=0.3)


@settings(max_examples=60, deadline=None)
@given(st.floats(-1.4, 1.4), st.floats(-3.0, 3.0))
def test_image_axes_are_the_rotation_columns(qx, qy):
    R = rotation_matrix(qx, qy)
    right, down = image_axes(optical_axis(qx, qy))
    np.testing.assert_allclose(right, R[:, 0], atol=1e-12)
    np.testing.assert_allclose(down, -R[:, 1], atol=1e-12)


@pytest.mark.parametrize("cam", [HD, ODD])
def test_visibility_is_the_projection(cam):
    pts, nrm = _cloud()
    poses = _poses()
    V, R = visibility_terms(poses[:, :3], optical_axis(poses[:, 3], poses[:, 4]), pts, nrm,
                            cam)
    for m, pose in enumerate(poses):
        ref, uv, depth = _reference_visible(cam, pose, pts, nrm)
        # a point a hair from the image border or the depth range may fall either way
        # with the two orders of arithmetic; nowhere else
        lo_u, hi_u, lo_v, hi_v = cam.image_bounds()
        edge = (np.minimum.reduce([np.abs(uv[:, 0] - lo_u), np.abs(uv[:, 0] - hi_u),
                                   np.abs(uv[:, 1] - lo_v), np.abs(uv[:, 1] - hi_v)]) < 1e-6)
        edge |= np.minimum(np.abs(depth - cam.near), np.abs(depth - cam.far)) < 1e-9
        assert np.array_equal(V[m] & ~edge, ref & ~edge)
        assert ref.sum() > 50  # the check has something to check
    # the kernel (matrix products) agrees with the definition, in float64 and float32
    axis = optical_axis(poses[:, 3], poses[:, 4])
    a = np.where(V, np.maximum(R, 0.0), 0.0)
    np.testing.assert_allclose(coverage_rows(poses[:, :3], axis, point_factors(pts, nrm), cam),
                               a, atol=1e-12)
    a32 = coverage_rows(poses[:, :3], axis, point_factors(pts, nrm, dtype=np.float32), cam)
    assert np.mean(np.abs(a32 - a) > 1e-4) < 1e-3
    np.testing.assert_allclose(coverage_matrix(poses[:, :3], axis, pts, nrm, cam), a,
                               atol=1e-12)


def test_points_on_the_image_border_and_depth_range():
    # a camera straight down; points at exact pixel positions and depths (every number
    # dyadic, so that the border cases are exact): the border belongs to the image,
    # and near and far to the depth range
    cam = PinholeCamera(fx=128.0, fy=128.0, cx=49.5, cy=29.5, width=100, height=60,
                        near=100.0, far=300.0)
    c, d = np.array([[0.0, 0.0, 200.0]]), np.array([[0.0, 0.0, -1.0]])
    right, down = image_axes(d[0])

    def at(u, v, z):
        return c[0] + z * d[0] + z * (u - cam.cx) / cam.fx * right \
            + z * (v - cam.cy) / cam.fy * down

    cases = [((-0.5, 10, 150), True), ((99.5, 10, 150), True), ((-0.75, 10, 150), False),
             ((99.75, 10, 150), False), ((20, -0.5, 150), True), ((20, 59.5, 150), True),
             ((20, 60.0, 150), False), ((20, 10, 100), True), ((20, 10, 99.5), False),
             ((20, 10, 300), True), ((20, 10, 300.5), False)]
    pts = np.array([at(*uvz) for uvz, _ in cases])
    nrm = np.tile([0.0, 0.0, 1.0], (len(pts), 1))
    V, R = visibility_terms(c, d, pts, nrm, cam)
    assert V[0].tolist() == [seen for _, seen in cases]
    a = coverage_rows(c, d, point_factors(pts, nrm), cam)
    assert ((a[0] > 0) == (V[0] & (R[0] > 0))).all()
    q = (pts - c[0]) * [1.0, -1.0, -1.0]  # the optical frame: image down is world -y
    assert cam.project(q)[1].tolist() == [seen for _, seen in cases]


def test_a_wide_image_sees_what_the_cone_misses():
    pts, nrm = _cloud(seed=3)
    poses = _poses(seed=4)
    c, d = poses[:, :3], optical_axis(poses[:, 3], poses[:, 4])
    v_cone, _ = visibility_terms(c, d, pts, nrm, CameraModel())
    v_hd, _ = visibility_terms(c, d, pts, nrm, HD)
    # the 35-degree cone lies inside the 1280 x 720 image (half-angles 51 and 35 deg)
    # up to the depth ranges' difference (distance vs. depth along the axis)
    assert v_hd.sum() > 1.3 * v_cone.sum()


def test_camera_file_round_trip_and_errors(tmp_path):
    for cam in (HD, ODD, CameraModel(fov_half=0.4, near=1.0, far=900.0, d_col=20.0)):
        save_camera(cam, tmp_path / "c.json")
        assert load_camera(tmp_path / "c.json") == cam
        assert camera_from_dict(camera_to_dict(cam)) == cam
    # Open3D's own intrinsic file
    o3d = pytest.importorskip("open3d")
    intr = o3d.camera.PinholeCameraIntrinsic(640, 480, 300.0, 340.0, 300.0, 250.0)
    o3d.io.write_pinhole_camera_intrinsic(str(tmp_path / "o3d.json"), intr)
    from problems.cameras import load_camera_file

    back = load_camera_file(tmp_path / "o3d.json", near=50.0, far=400.0)
    assert back == ODD
    # COLMAP (pixel centres at 0.5: cx comes back 0.5 lower), a K matrix with its size
    (tmp_path / "cameras.txt").write_text("# camera list\n1 PINHOLE 640 480 300 340 300.5 250.5\n")
    assert load_camera_file(tmp_path / "cameras.txt", near=50.0, far=400.0) == ODD
    np.savetxt(tmp_path / "K.txt", ODD.matrix())
    assert load_camera_file(tmp_path / "K.txt", size=(640, 480), near=50.0, far=400.0) == ODD
    with pytest.raises(InvalidFileError, match="gives no image size"):
        load_camera_file(tmp_path / "K.txt")
    with pytest.raises(InvalidParameterError, match="differs from"):
        load_camera_file(tmp_path / "cameras.txt", size=(320, 240))
    bad = [({"schema": "coverage-opt/camera@1", "model": "pinhole", "fx": 1.0}, "camera.width' is missing"),
           ({"schema": "coverage-opt/camera@1", "model": "pinhole", "fx": 1.0, "fy": 1.0,
             "cx": 0.0, "cy": 0.0, "width": 2.5, "height": 2}, "camera.width"),
           ({"schema": "coverage-opt/camera@1", "model": "cone", "fov_half_rad": 2.0},
            "fov_half must be in"),
           ({"schema": "coverage-opt/camera@1", "model": "zoom"}, "must be 'cone' or"),
           ({"schema": "coverage-opt/instance@1"}, "no 'camera' block"),
           ({"schema": "x", "width": 3}, "is not a camera file")]
    for data, msg in bad:
        (tmp_path / "bad.json").write_text(json.dumps(data))
        with pytest.raises(InvalidFileError, match=msg):
            load_camera(tmp_path / "bad.json")


def test_open3d_projects_every_visible_point_inside_the_image(tmp_path, small_scene, capsys):
    """Plan with a pinhole, export for Open3D, and let Open3D's own camera objects say
    where the points the planner counts as seen land."""
    o3d = pytest.importorskip("open3d")
    from problems.scenes import save_scene

    save_scene(small_scene, tmp_path / "s.npz")
    save_camera(ODD, tmp_path / "cam.json")
    rc = main(["goal", "--scene", str(tmp_path / "s.npz"), "--frame", "5", "--solver",
               "greedy", "--quiet", "--camera", str(tmp_path / "cam.json"),
               "-o", str(tmp_path / "g.json")])
    assert rc == 0, capsys.readouterr().err
    g = json.loads((tmp_path / "g.json").read_text())
    assert g["camera"]["model"] == "pinhole" and g["camera"]["fx"] == 300.0
    rc = main(["export-poses", str(tmp_path / "g.json"), "--format", "open3d",
               "-o", str(tmp_path / "traj.json")])
    assert rc == 0, capsys.readouterr().err
    traj = o3d.io.read_pinhole_camera_trajectory(str(tmp_path / "traj.json"))
    poses = np.array([c["position_mm"] + c["rotation_rad"] for c in g["cameras"]])
    pts, nrm = small_scene.points[5], small_scene.normals[5]
    V, _ = visibility_terms(poses[:, :3], optical_axis(poses[:, 3], poses[:, 4]), pts, nrm,
                            ODD)
    assert V.sum() > 100
    for m, par in enumerate(traj.parameters):
        K = np.asarray(par.intrinsic.intrinsic_matrix)
        assert (par.intrinsic.width, par.intrinsic.height) == (640, 480)
        q = (np.asarray(par.extrinsic) @ np.c_[pts, np.ones(len(pts))].T)[:3]
        uv = (K @ q)[:2] / q[2]
        z = q[2]
        inside = ((uv[0] >= -0.5) & (uv[0] <= 639.5) & (uv[1] >= -0.5) & (uv[1] <= 479.5)
                  & (z >= ODD.near) & (z <= ODD.far))
        # every seen point is inside; every point inside and facing the camera is seen
        assert np.all(inside[V[m]])
        faces = np.einsum("pk,pk->p", poses[m, :3] - pts, nrm) > 0
        margin = np.minimum.reduce([uv[0] + 0.5, 639.5 - uv[0], uv[1] + 0.5, 479.5 - uv[1]])
        sure = inside & faces & (margin > 1e-6)
        assert np.all(V[m][sure])


def test_commands_take_a_camera(tmp_path, small_scene, capsys):
    from problems.scenes import save_scene

    save_scene(small_scene, tmp_path / "s.npz")
    save_camera(HD, tmp_path / "cam.json")
    scene = ["--scene", str(tmp_path / "s.npz")]
    cam = ["--camera", str(tmp_path / "cam.json")]
    for extra in (cam, []):
        rc = main(["instance", *scene, "--frame", "2", *extra, "-o",
                   str(tmp_path / f"i{len(extra)}.json")])
        assert rc == 0, capsys.readouterr().err
    wide = json.loads((tmp_path / "i2.json").read_text())
    cone = json.loads((tmp_path / "i0.json").read_text())
    assert len(wide["coverage"]) > len(cone["coverage"])
    # the run is scored with the goal's camera, and says which
    rc = main(["goal", *scene, "--frame", "11", "--solver", "greedy", "--quiet", *cam,
               "-o", str(tmp_path / "g.json")])
    assert rc == 0, capsys.readouterr().err
    rc = main(["interpolate", *scene, "--goal", str(tmp_path / "g.json"), "--method", "st",
               "-o", str(tmp_path / "r.json")])
    assert rc == 0, capsys.readouterr().err
    run = json.loads((tmp_path / "r.json").read_text())
    assert run["camera"] == camera_to_dict(HD)
    # the viewer and the plots check the run against the scene with the run's camera
    rc = main(["view", str(tmp_path / "r.json"), *scene, "-o", str(tmp_path / "v.html")])
    assert rc == 0, capsys.readouterr().err
    from coverage_opt.viewer.data import check_run_scene

    check_run_scene(run, small_scene, "r.json")
    with pytest.raises(InvalidParameterError, match="the scene does not match the run"):
        check_run_scene(run, small_scene, "r.json", camera=CameraModel())
    # a sweep builds its instances with the camera too (and names it in its digest)
    for name, extra in (("cam", cam), ("cone", [])):
        rc = main(["sweep", *scene, "--frames", "0:2", "--solver", "greedy", "--workers", "0",
                   *extra, "-o", str(tmp_path / f"{name}.jsonl")])
        assert rc == 0, capsys.readouterr().err
    rows = {n: [json.loads(x) for x in (tmp_path / f"{n}.jsonl").read_text().splitlines()]
            for n in ("cam", "cone")}
    assert rows["cam"][0]["sweep"] != rows["cone"][0]["sweep"]
    assert rows["cam"][0]["objective"] != rows["cone"][0]["objective"]
    # errors: one line, non-zero
    capsys.readouterr()
    rc = main(["instance", *scene, "--frame", "2", *cam, "--fov-deg", "30"])
    assert rc == 1 and "either --camera or --fov-deg" in capsys.readouterr().err
    (tmp_path / "bad.json").write_text('{"schema": "coverage-opt/camera@1", "model": "pinhole",'
                                       ' "width": 64, "height": 48}')
    rc = main(["goal", *scene, "--frame", "1", "--solver", "greedy", "--camera",
               str(tmp_path / "bad.json")])
    err = capsys.readouterr().err
    assert rc == 1 and err.count("\n") == 1 and "camera.fx" in err
    rc = main(["goal", *scene, "--frame", "1", "--solver", "greedy", "--camera-size", "3x3"])
    assert rc == 1 and "--camera-size goes with --camera" in capsys.readouterr().err
    # a recording's own intrinsics: a ROS CameraInfo YAML, and a bare K with its size
    (tmp_path / "info.yaml").write_text(
        "image_width: 1280\nimage_height: 720\ncamera_name: endoscope\ncamera_matrix:\n"
        "  rows: 3\n  cols: 3\n  data: [512, 0, 639.5, 0, 512, 359.5, 0, 0, 1]\n"
        "distortion_model: plumb_bob\n")
    np.savetxt(tmp_path / "K.txt", HD.matrix())
    for extra in (["--camera", str(tmp_path / "info.yaml")],
                  ["--camera", str(tmp_path / "K.txt"), "--camera-size", "1280x720"]):
        rc = main(["instance", *scene, "--frame", "2", *extra, "-o", str(tmp_path / "k.json")])
        assert rc == 0, capsys.readouterr().err
        assert json.loads((tmp_path / "k.json").read_text())["coverage"] == wide["coverage"]
    rc = main(["instance", *scene, "--frame", "2", "--camera", str(tmp_path / "K.txt")])
    err = capsys.readouterr().err
    assert rc == 1 and err.count("\n") == 1 and "gives no image size" in err, err


def test_exports_use_the_pinhole_intrinsics(tmp_path):
    from coverage_opt.io import save_poses
    from problems.table1 import goal_poses

    save_poses(goal_poses(), tmp_path / "g.json", frame=66, camera=ODD)
    ns = json.loads(export_poses(tmp_path / "g.json", "nerfstudio",
                                 tmp_path / "t.json").read_text())
    # nerfstudio puts the top-left pixel's corner at (0, 0): OpenCV's cx plus 0.5
    assert (ns["fl_x"], ns["fl_y"], ns["cx"], ns["cy"], ns["w"], ns["h"]) == \
        (300.0, 340.0, 300.5, 250.5, 640, 480)
    o = json.loads(export_poses(tmp_path / "g.json", "open3d", tmp_path / "o.json").read_text())
    K = np.array(o["parameters"][0]["intrinsic"]["intrinsic_matrix"]).reshape(3, 3, order="F")
    np.testing.assert_array_equal(K, ODD.matrix())
    with pytest.raises(InvalidParameterError, match="differs from the pinhole camera's"):
        export_poses(tmp_path / "g.json", "open3d", tmp_path / "x.json", image_size=(320, 240))
    assert not (tmp_path / "x.json").exists()
