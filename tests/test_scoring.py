"""Scoring against a literal per-pair implementation of the project's conventions (docs/conventions.rst, Visibility, reconstructability and weights; docs/conventions.rst, The motion penalty and the budget)."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from coverage_opt.geometry import CameraModel, Wall, optical_axis, quaternion
from coverage_opt.scoring import (
    MotionParams,
    candidate_poses,
    coverage_matrix,
    coverage_tensor,
    frame_metrics,
    motion_cost,
    tool_weights,
    visibility_terms,
)
from problems.instances import build_instance
from problems.table1 import initial_poses


def reference_a(c, d, p, n, fov=np.deg2rad(35), near=10.0, far=600.0):
    """the project's conventions (docs/conventions.rst, Visibility, reconstructability and weights), one pair at a time, with arccos as written."""
    v = p - c
    dist = np.linalg.norm(v)
    u = v / dist
    gamma = np.arccos(np.clip(u @ d, -1, 1))
    beta = np.arccos(np.clip(-u @ n, -1, 1))
    V = gamma <= fov and beta < np.pi / 2 and near <= dist <= far
    if beta < 0.1:
        R = 0.0
    elif beta > 1 or gamma > 1:
        R = min(np.cos(beta), np.cos(gamma))
    else:
        R = 1.0
    return R * V, V, R


def test_coverage_matrix_matches_reference(small_scene):
    poses = initial_poses()
    cand = candidate_poses(poses).reshape(-1, 5)
    axis = optical_axis(cand[:, 3], cand[:, 4])
    p, n = small_scene.points[5], small_scene.normals[5]
    a = coverage_matrix(cand[:, :3], axis, p, n)
    ref = np.array([[reference_a(c, d, pj, nj)[0] for pj, nj in zip(p, n)]
                    for c, d in zip(cand[:, :3], axis)])
    np.testing.assert_allclose(a, ref, atol=1e-9, rtol=0)
    V, R = visibility_terms(cand[:, :3], axis, p, n)
    np.testing.assert_allclose(R * V, ref, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_coverage_random_geometry(seed):
    rng = np.random.default_rng(seed)
    c = rng.uniform([-200, -200, 150], [200, 200, 300], (4, 3))
    d = optical_axis(rng.uniform(-1, 1, 4), rng.uniform(-1, 1, 4))
    p = rng.uniform([-150, -150, 0], [150, 150, 140], (30, 3))
    n = rng.normal(size=(30, 3))
    n[:, 2] = np.abs(n[:, 2])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    a = coverage_matrix(c, d, p, n, CameraModel(fov_half=0.7))
    ref = np.array([[reference_a(ci, di, pj, nj, fov=0.7)[0] for pj, nj in zip(p, n)]
                    for ci, di in zip(c, d)])
    np.testing.assert_allclose(a, ref, atol=1e-9)


def test_r_thresholds_in_order():
    c = np.zeros((1, 3))
    d = np.array([[0.0, 0.0, -1.0]])
    p = np.array([[0.0, 0.0, -100.0]])
    # beta = 0 (normal straight back at the camera): specular, R = 0
    a = coverage_matrix(c, d, p, np.array([[0.0, 0.0, 1.0]]))
    assert a[0, 0] == 0.0
    # beta = 0.5: R = 1
    n = np.array([[np.sin(0.5), 0.0, np.cos(0.5)]])
    assert coverage_matrix(c, d, p, n)[0, 0] == 1.0
    # beta = 1.2: R = cos(1.2)
    n = np.array([[np.sin(1.2), 0.0, np.cos(1.2)]])
    assert abs(coverage_matrix(c, d, p, n)[0, 0] - np.cos(1.2)) < 1e-12
    # facing away: not visible
    assert coverage_matrix(c, d, p, np.array([[0.0, 0.0, -1.0]]))[0, 0] == 0.0


def test_depth_range():
    c = np.zeros((1, 3))
    d = np.array([[0.0, 0.0, -1.0]])
    n = np.array([[np.sin(0.5), 0.0, np.cos(0.5)]])
    assert coverage_matrix(c, d, [[0, 0, -5.0]], n)[0, 0] == 0.0     # nearer than near
    assert coverage_matrix(c, d, [[0, 0, -700.0]], n)[0, 0] == 0.0   # beyond far


def test_weights():
    w = tool_weights([[0, 0, 0], [0, 0, 5], [0, 0, 40]], [0, 0, 0])
    np.testing.assert_allclose(w, [0.1, 0.1, 1 / 40])


def test_candidate_lattice_and_bounds():
    poses = initial_poses().copy()
    poses[0, 0] = 195.0
    cand = candidate_poses(poses, 2.0)
    assert cand.shape == (6, 9, 5)
    np.testing.assert_allclose(cand[1, 1, :2] - cand[1, 0, :2], [10, 0])
    np.testing.assert_allclose(cand[1, 8, 3:] - cand[1, 0, 3:], [0, -np.pi / 100])
    # +x would leave the bounds: a copy of stay
    np.testing.assert_allclose(cand[0, 1], cand[0, 0])
    np.testing.assert_allclose(cand[..., 2], Wall().height(cand[..., 0], cand[..., 1], 2.0))


def test_motion_cost_literal():
    rng = np.random.default_rng(0)
    cur = initial_poses()
    cand = candidate_poses(cur)
    pm1 = rng.normal(size=(6, 3))
    pm2 = rng.uniform(0.99, 1.0, 6)
    prm = MotionParams()
    M = motion_cost(cur, cand, pm1, pm2, prm)
    for i in range(6):
        for k in range(9):
            m1 = cur[i, :3] - cand[i, k, :3]
            m2 = abs(quaternion(cur[i, 3], cur[i, 4]) @ quaternion(cand[i, k, 3], cand[i, k, 4]))
            ref = (np.linalg.norm(m1) + prm.a1 * abs(m2 - 1) + prm.a2 * np.linalg.norm(m1 - pm1[i])
                   + prm.a3 * abs(m2 - pm2[i]))
            assert abs(M[i, k] - ref) < 1e-9
    # at the start stay is free, and one rot_step costs about 2.5 mm of travel plus a3 term
    M0 = motion_cost(cur, cand)
    np.testing.assert_allclose(M0[:, 0], 0, atol=1e-12)
    np.testing.assert_allclose(M0[:, 5], (2e4 + 1e4) * (1 - np.cos(np.pi / 200)), rtol=1e-6)


def test_build_instance_matches_spec(small_scene):
    frame = 7
    poses = initial_poses()
    inst = build_instance(small_scene, frame, poses)
    off = small_scene.wall_offset[frame]
    cand = candidate_poses(Wall().place(poses, off), off)
    p, n = small_scene.points[frame], small_scene.normals[frame]
    np.testing.assert_allclose(inst.coverage, coverage_tensor(cand, p, n), atol=1e-12)
    for i, k in [(0, 0), (2, 3), (5, 8)]:
        axis = optical_axis(cand[i, k, 3], cand[i, k, 4])
        ref = [reference_a(cand[i, k, :3], axis, pj, nj)[0] for pj, nj in zip(p, n)]
        np.testing.assert_allclose(inst.coverage[i, k], ref, atol=1e-9)
    np.testing.assert_allclose(inst.weights, tool_weights(p, small_scene.tool_tip[frame]))
    assert inst.budget == 40.0 and inst.semantics == "binary"


def test_occlusion_option_only_removes_coverage(small_scene):
    poses = initial_poses()
    cand = candidate_poses(poses)
    p, n = small_scene.points[0], small_scene.normals[0]
    a = coverage_tensor(cand, p, n)
    ao = coverage_tensor(cand, p, n, occlusion=True)
    assert np.all(ao <= a)
    assert np.all((ao == a) | (ao == 0))


def test_frame_metrics(small_scene):
    poses = initial_poses()
    met = frame_metrics(poses, small_scene.points[0], small_scene.normals[0],
                        small_scene.tool_tip[0], small_scene.d_m)
    axis = optical_axis(poses[:, 3], poses[:, 4])
    A = np.array([[reference_a(c, d, pj, nj)[0] for pj, nj in
                   zip(small_scene.points[0], small_scene.normals[0])] for c, d in
                  zip(poses[:, :3], axis)])
    assert abs(met["vr"] - A.sum() / A.size) < 1e-12
    assert met["reconstructed"] == int(np.sum(A.sum(axis=0) >= 2 - 1e-9))


@settings(max_examples=12, deadline=None)
@given(st.integers(0, 11), st.integers(0, 2**31 - 1))
def test_instance_for_any_poses_and_frame_matches_spec(small_scene, frame, seed):
    """Random in-bounds poses and frames: every a, w and M entry equals the text of the conventions."""
    rng = np.random.default_rng(seed)
    poses = np.column_stack([rng.uniform(-195, 195, (3, 2)), np.zeros(3),
                             rng.uniform(-0.8, 0.8, (3, 2))])
    pm1 = rng.normal(size=(3, 3))
    pm2 = rng.uniform(0.995, 1.0, 3)
    inst = build_instance(small_scene, frame, poses, prev_m1=pm1, prev_m2=pm2)
    wall = Wall()
    off = wall.offset(frame)
    cur = wall.place(poses, off)
    p, n = small_scene.points[frame], small_scene.normals[frame]
    q = small_scene.tool_tip[frame]
    for i in range(3):
        for k in range(9):
            mv = [np.zeros(4)] + [np.eye(4)[d] * s * (10 if d < 2 else np.pi / 100)
                                  for d in range(4) for s in (1, -1)]
            cand = cur[i].copy()
            cand[[0, 1, 3, 4]] += mv[k]
            if abs(cand[0]) > 200 or abs(cand[1]) > 200:
                cand = cur[i].copy()
            cand[2] = 3.05 + off + np.sqrt(281.6**2 - cand[0] ** 2 - cand[1] ** 2)
            axis = optical_axis(cand[3], cand[4])
            ref = [reference_a(cand[:3], axis, pj, nj)[0] for pj, nj in zip(p[::11], n[::11])]
            np.testing.assert_allclose(inst.coverage[i, k, ::11], ref, atol=1e-9)
            m1 = cur[i, :3] - cand[:3]
            m2 = abs(quaternion(cur[i, 3], cur[i, 4]) @ quaternion(cand[3], cand[4]))
            ref_m = (np.linalg.norm(m1) + 2e4 * abs(m2 - 1) + 0.5 * np.linalg.norm(m1 - pm1[i])
                     + 1e4 * abs(m2 - pm2[i]))
            assert abs(inst.motion_cost[i, k] - ref_m) < 1e-9
    ref_w = 1 / np.maximum(np.linalg.norm(p - q, axis=1), 10)
    np.testing.assert_allclose(inst.weights, ref_w, rtol=1e-12)
