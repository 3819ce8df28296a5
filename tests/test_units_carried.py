"""The recording's unit, carried from the scene to goal and run files and to every
export; the tool track's own unit; ROS stamps and frame ids; nerfstudio image paths."""

import json

import numpy as np
import pytest

from coverage_opt.cli import main
from coverage_opt.errors import InvalidParameterError
from coverage_opt.io import load_poses, save_poses
from coverage_opt.io.export_poses import export_poses, read_goal, ros_stamp
from problems.scenes import load_scene
from problems.sequences import scene_from_clouds
from problems.table1 import goal_poses

pytestmark = pytest.mark.fast

N_FRAMES = 4


def _surface_m(n, f):
    """A bumpy tissue patch in metres (about 0.3 m across, 0.02 to 0.08 m high)."""
    rng = np.random.default_rng([11, f])
    xy = rng.uniform(-0.15, 0.15, (n, 2))
    z = 0.02 + 0.06 * np.exp(-(xy ** 2).sum(axis=1) / (2 * 0.05 ** 2)) + 0.002 * f
    return np.column_stack([xy, z])


@pytest.fixture
def metre_recording(tmp_path):
    """Four frames in metres, written by Open3D (binary PLY with normals), and a tool
    track in millimetres."""
    o3d = pytest.importorskip("open3d")
    d = tmp_path / "rec"
    d.mkdir()
    for f in range(N_FRAMES):
        pc = o3d.geometry.PointCloud()
        pc.points = o3d.utility.Vector3dVector(_surface_m(400, f))
        pc.estimate_normals()
        pc.orient_normals_to_align_with_direction([0.0, 0.0, 1.0])
        o3d.io.write_point_cloud(str(d / f"f{f}.ply"), pc)
    track = tmp_path / "tool_mm.csv"
    track.write_text("frame,x,y,z\n" + "".join(f"{f},{5.0 * f},0,90\n" for f in range(N_FRAMES)))
    return d, track


def test_metres_in_metres_out(metre_recording, tmp_path, capsys):
    d, track = metre_recording
    s, g, r = (tmp_path / n for n in ("s.npz", "g.json", "r.json"))
    rc = main(["scene", "--clouds", str(d), "--units", "m", "--tool-track", str(track),
               "--tool-track-units", "mm", "-o", str(s)])
    assert rc == 0, capsys.readouterr().err
    scene = load_scene(s)
    assert scene.source_units == "m"
    assert scene.metadata["units"] == "m" and scene.metadata["tool_track_units"] == "mm"
    np.testing.assert_allclose(scene.tool_tip[2], [10.0, 0.0, 90.0])  # mm, as the track says
    rc = main(["goal", "--scene", str(s), "--frame", "3", "--solver", "greedy", "--quiet",
               "-o", str(g)])
    assert rc == 0, capsys.readouterr().err
    goal = json.loads(g.read_text())
    assert goal["source_units"] == "m" and goal["conventions"]["units"] == "mm"
    poses_mm = load_poses(g)
    # exports default to the recording's unit: the poses land on the user's own cloud
    for fmt in ("open3d", "nerfstudio"):
        rc = main(["export-poses", str(g), "--format", fmt, "-o", str(tmp_path / f"{fmt}.json")])
        assert rc == 0, capsys.readouterr().err
    o3d = pytest.importorskip("open3d")
    traj = o3d.io.read_pinhole_camera_trajectory(str(tmp_path / "open3d.json"))
    for par, pose in zip(traj.parameters, poses_mm):
        centre = -np.asarray(par.extrinsic)[:3, :3].T @ np.asarray(par.extrinsic)[:3, 3]
        np.testing.assert_allclose(centre, pose[:3] / 1000.0, atol=1e-12)
    cloud = np.asarray(o3d.io.read_point_cloud(str(d / "f3.ply")).points)
    # the tissue lies about 0.2 to 0.3 m in front of the cameras, not 200 m
    e = np.asarray(traj.parameters[0].extrinsic)
    depth = (e[:3, :3] @ cloud.T + e[:3, 3:4])[2]
    assert 0.1 < np.median(depth) < 0.5
    ns = json.loads((tmp_path / "nerfstudio.json").read_text())
    assert ns["units"] == "m"
    np.testing.assert_allclose(np.array(ns["frames"][0]["transform_matrix"])[:3, 3],
                               poses_mm[0, :3] / 1000.0)
    # --units overrides; ROS is metres whatever the recording
    rc = main(["export-poses", str(g), "--format", "open3d", "--units", "mm",
               "-o", str(tmp_path / "mm.json")])
    assert rc == 0, capsys.readouterr().err
    ext = np.array(json.loads((tmp_path / "mm.json").read_text())["parameters"][0]["extrinsic"])
    c_mm = -ext.reshape(4, 4, order="F")[:3, :3].T @ ext.reshape(4, 4, order="F")[:3, 3]
    np.testing.assert_allclose(c_mm, poses_mm[0, :3], atol=1e-9)
    # and the run file carries it too, and exports from it the same way
    rc = main(["interpolate", "--scene", str(s), "--goal", str(g), "--method", "st",
               "-o", str(r)])
    assert rc == 0, capsys.readouterr().err
    assert json.loads(r.read_text())["source_units"] == "m"
    assert read_goal(r)["source_units"] == "m"


def test_a_millimetre_scene_exports_millimetres(tmp_path, small_scene):
    from coverage_opt.goal import find_goal_poses

    res = find_goal_poses(small_scene, 3, solver="greedy", max_iter=2)
    assert res.source_units == "mm"
    res.save(tmp_path / "g.json")
    from coverage_opt.goal import load_goal

    assert load_goal(tmp_path / "g.json").to_dict() == res.to_dict()
    o = json.loads(export_poses(tmp_path / "g.json", "open3d", tmp_path / "o.json").read_text())
    e = np.array(o["parameters"][0]["extrinsic"]).reshape(4, 4, order="F")
    np.testing.assert_allclose(-e[:3, :3].T @ e[:3, 3], res.poses[0, :3], atol=1e-9)


def test_tool_track_in_its_own_unit_far_from_the_cloud_names_both(metre_recording, tmp_path,
                                                                  capsys):
    d, _ = metre_recording
    far = tmp_path / "far.csv"  # in metres, but said to be mm... and vice versa
    far.write_text("frame,x,y,z\n" + "".join(f"{f},0,0,90\n" for f in range(N_FRAMES)))
    rc = main(["scene", "--clouds", str(d), "--units", "m", "--tool-track", str(far),
               "--tool-track-units", "m", "-o", str(tmp_path / "s.npz")])
    err = capsys.readouterr().err
    assert rc == 1 and err.count("\n") == 1
    assert "tool track (m)" in err and "the cloud (m)" in err and "10 times" in err
    assert not (tmp_path / "s.npz").exists()
    with pytest.raises(InvalidParameterError, match=r"tip's unit \(m\) or the cloud's \(m\)"):
        scene_from_clouds(d, units="m", tool_track=far, tool_track_units="m")
    # within ten extents it is taken as given
    near = tmp_path / "near.csv"
    near.write_text("frame,x,y,z\n" + "".join(f"{f},0,0,900\n" for f in range(N_FRAMES)))
    s = scene_from_clouds(d, units="m", tool_track=near, tool_track_units="mm")
    assert s.tool_tip[0, 2] == 900.0


def test_ros_stamp_and_frame_id(tmp_path, capsys):
    save_poses(goal_poses(), tmp_path / "g.json", frame=66)
    out = tmp_path / "ros.json"
    rc = main(["export-poses", str(tmp_path / "g.json"), "--format", "ros", "--frame-id",
               "endoscope_base", "-o", str(out)])
    assert rc == 0, capsys.readouterr().err
    h = json.loads(out.read_text())["header"]
    assert h == {"stamp": {"sec": 2, "nanosec": 0}, "frame_id": "endoscope_base"}  # 66 / 33
    rc = main(["export-poses", str(tmp_path / "g.json"), "--format", "ros", "--stamp",
               "1700000000.25", "-o", str(out)])
    assert rc == 0
    assert json.loads(out.read_text())["header"]["stamp"] == {"sec": 1700000000,
                                                              "nanosec": 250000000}
    assert ros_stamp(0.0) == {"sec": 0, "nanosec": 0}
    capsys.readouterr()
    for extra, msg in ((["--frame-id", " "], "frame_id must be a non-empty string"),
                       (["--stamp", "-1"], "stamp must be a finite number >= 0"),
                       (["--images", str(tmp_path)], "go with the nerfstudio format")):
        rc = main(["export-poses", str(tmp_path / "g.json"), "--format", "ros", *extra,
                   "-o", str(tmp_path / "bad.json")])
        err = capsys.readouterr().err
        assert rc == 1 and err.count("\n") == 1 and msg in err, err
        assert not (tmp_path / "bad.json").exists()
    rc = main(["export-poses", str(tmp_path / "g.json"), "--format", "open3d", "--frame-id",
               "x", "-o", str(tmp_path / "bad.json")])
    assert rc == 1 and "go with the ros format" in capsys.readouterr().err


def test_nerfstudio_image_paths(tmp_path, capsys):
    imageio = pytest.importorskip("imageio.v3")
    save_poses(goal_poses(), tmp_path / "g.json", frame=0)
    shots = tmp_path / "shots"
    shots.mkdir()
    for i in (10, 2, 1, 3, 4, 5):  # natural order: 1, 2, 3, 4, 5, 10
        imageio.imwrite(shots / f"cam{i}.png", np.zeros((4, 6, 3), dtype=np.uint8))
    (shots / "notes.txt").write_text("not an image\n")
    out_dir = tmp_path / "export"
    out_dir.mkdir()
    rc = main(["export-poses", str(tmp_path / "g.json"), "--format", "nerfstudio", "--images",
               str(shots), "-o", str(out_dir / "transforms.json")])
    assert rc == 0, capsys.readouterr().err
    t = json.loads((out_dir / "transforms.json").read_text())
    paths = [f["file_path"] for f in t["frames"]]
    assert paths == [f"../shots/cam{i}.png" for i in (1, 2, 3, 4, 5, 10)]
    assert all((out_dir / p).exists() for p in paths) and "note" not in t
    rc = main(["export-poses", str(tmp_path / "g.json"), "--format", "nerfstudio",
               "--image-template", "rgb/{index:03d}_{id}.jpg", "-o", str(out_dir / "t2.json")])
    assert rc == 0
    t2 = json.loads((out_dir / "t2.json").read_text())
    assert t2["frames"][1]["file_path"] == "rgb/001_1.jpg" and "note" not in t2
    plain = json.loads(export_poses(tmp_path / "g.json", "nerfstudio",
                                    tmp_path / "t3.json").read_text())
    assert plain["frames"][0]["file_path"] == "images/camera_0.png"
    assert "none exists yet" in plain["note"]
    capsys.readouterr()
    (shots / "cam10.png").unlink()
    for extra, msg in ((["--images", str(shots)], "5 images for 6 cameras"),
                       (["--images", str(tmp_path / "none")], "no such folder"),
                       (["--image-template", "x{nope}.png"], "does not format")):
        rc = main(["export-poses", str(tmp_path / "g.json"), "--format", "nerfstudio", *extra,
                   "-o", str(tmp_path / "bad.json")])
        err = capsys.readouterr().err
        assert rc == 1 and err.count("\n") == 1 and msg in err, err


def test_a_depth_recording_exports_in_its_own_coordinates(tmp_path, capsys):
    """Depth frames written with imageio, read with their K: the planner places them
    under its cameras; the exports put the cameras back into the recording's own frame
    (its first camera's optical frame), where Open3D's back-projection of the same
    images lies."""
    imageio = pytest.importorskip("imageio.v3")
    o3d = pytest.importorskip("open3d")
    from scipy.spatial import cKDTree

    (tmp_path / "depth").mkdir()
    v, u = np.mgrid[0:96, 0:128]
    for f in range(3):
        z = 80 - 12 * np.exp(-((u - 64) ** 2 + (v - 40) ** 2) / 900.0) + f  # mm
        imageio.imwrite(tmp_path / "depth" / f"{f:03d}.png", np.round(z).astype(np.uint16))
    K = [[110.0, 0, 63.5], [0, 110.0, 47.5], [0, 0, 1]]
    np.savetxt(tmp_path / "K.txt", K)
    s, g = tmp_path / "s.npz", tmp_path / "g.json"
    rc = main(["scene", "--depth", str(tmp_path / "depth"), "--intrinsics",
               str(tmp_path / "K.txt"), "--points", "800", "-o", str(s)])
    assert rc == 0, capsys.readouterr().err
    scene = load_scene(s)
    S = scene.source_to_world
    assert S is not None and scene.source_units == "mm"
    rc = main(["goal", "--scene", str(s), "--frame", "0", "--solver", "greedy", "--quiet",
               "-o", str(g)])
    assert rc == 0, capsys.readouterr().err
    assert np.allclose(json.loads(g.read_text())["source_to_world"], S)
    for where in ("source", "world"):
        rc = main(["export-poses", str(g), "--format", "open3d", "--coordinates", where,
                   "-o", str(tmp_path / f"{where}.json")])
        assert rc == 0, capsys.readouterr().err
    src = o3d.io.read_pinhole_camera_trajectory(str(tmp_path / "source.json"))
    wld = o3d.io.read_pinhole_camera_trajectory(str(tmp_path / "world.json"))
    # the default is the recording's coordinates
    rc = main(["export-poses", str(g), "--format", "open3d", "-o", str(tmp_path / "d.json")])
    assert json.loads((tmp_path / "d.json").read_text())["coordinates"] == "source"
    # Open3D's own back-projection of frame 0, in mm, in the first camera's frame
    intr = o3d.camera.PinholeCameraIntrinsic(128, 96, 110.0, 110.0, 63.5, 47.5)
    img = o3d.t.io.read_image(str(tmp_path / "depth" / "000.png")).to_legacy()
    cloud = np.asarray(o3d.geometry.PointCloud.create_from_depth_image(
        img, intr, depth_scale=1.0, depth_trunc=1e6).points)
    # the scene's frame 0, taken back to the recording's coordinates, is that cloud
    back = scene.points[0] @ np.linalg.inv(S)[:3, :3].T + np.linalg.inv(S)[:3, 3]
    dist, _ = cKDTree(cloud).query(back)
    assert np.max(dist) < 1e-6
    # and each camera sees those points where it sees the scene's: same camera coordinates
    for ps, pw in zip(src.parameters, wld.parameters):
        es, ew = np.asarray(ps.extrinsic), np.asarray(pw.extrinsic)
        q_src = back @ es[:3, :3].T + es[:3, 3]
        q_wld = scene.points[0] @ ew[:3, :3].T + ew[:3, 3]
        np.testing.assert_allclose(q_src, q_wld, atol=1e-6)
    # ROS and nerfstudio in the same coordinates
    rc = main(["export-poses", str(g), "--format", "ros", "-o", str(tmp_path / "ros.json")])
    assert rc == 0
    ros = json.loads((tmp_path / "ros.json").read_text())
    e0 = np.asarray(src.parameters[0].extrinsic)
    centre = -e0[:3, :3].T @ e0[:3, 3]
    p0 = ros["poses"][0]["position"]
    np.testing.assert_allclose([p0["x"], p0["y"], p0["z"]], centre / 1000.0, atol=1e-9)
    # a goal on clouds has no placement to undo
    save_poses(goal_poses(), tmp_path / "plain.json")
    with pytest.raises(InvalidParameterError, match="coordinates='source' needs"):
        export_poses(tmp_path / "plain.json", "ros", tmp_path / "x.json", coordinates="source")
