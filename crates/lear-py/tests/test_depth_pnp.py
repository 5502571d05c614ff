"""Depth images, GT flow and PnP: against numpy transcriptions, exact synthetic cases and the
`lear depth` binary."""

import numpy as np
import pytest

import lear
from conftest import run

CAMERA = {"model": "PINHOLE", "width": 64, "height": 48, "params": [60.0, 62.0, 32.0, 24.0]}


def wall_points(seed=0, n=4000):
    rng = np.random.default_rng(seed)
    u = rng.uniform(1, 63, n)
    v = rng.uniform(1, 47, n)
    z = rng.uniform(2, 12, n)
    fx, fy, cx, cy = CAMERA["params"]
    return np.stack([(u - cx) * z / fx, (v - cy) * z / fy, z], axis=1).astype(np.float32)


def pose(rx=0.0, ry=0.0, rz=0.0, t=(0.0, 0.0, 0.0)):
    cx, sx = np.cos(rx), np.sin(rx)
    cy, sy = np.cos(ry), np.sin(ry)
    cz, sz = np.cos(rz), np.sin(rz)
    r = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]]) @ np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]]) @ np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    m = np.eye(4)
    m[:3, :3] = r
    m[:3, 3] = t
    return m


def test_depth_image_is_the_nearest_point_per_pixel():
    points = wall_points()
    depth, index = lear.depth_image(points, CAMERA, occlusion=False)
    fx, fy, cx, cy = CAMERA["params"]
    p = points.astype(np.float64)
    col = np.floor(fx * p[:, 0] / p[:, 2] + cx).astype(int)
    row = np.floor(fy * p[:, 1] / p[:, 2] + cy).astype(int)
    want = np.zeros((48, 64), np.float32)
    owner = np.full((48, 64), -1, np.int32)
    for i in np.argsort(p[:, 2], kind="stable")[::-1]:  # nearest written last; ties: lower index
        want[row[i], col[i]] = points[i, 2]
        owner[row[i], col[i]] = i
    np.testing.assert_array_equal(depth, want)
    np.testing.assert_array_equal(index, owner)
    assert depth.dtype == np.float32 and index.dtype == np.int32


def test_occlusion_filter_only_removes_points():
    points = wall_points(1)
    raw, _ = lear.depth_image(points, CAMERA, occlusion=False)
    filtered, _ = lear.depth_image(points, CAMERA)
    kept = filtered > 0
    np.testing.assert_array_equal(filtered[kept], raw[kept])
    assert kept.sum() < (raw > 0).sum()


def test_a_pose_moves_the_map_into_the_camera():
    points = wall_points(2)
    m = pose(0.02, -0.01, 0.03, (0.1, -0.05, 0.2))
    world = (np.linalg.inv(m) @ np.c_[points, np.ones(len(points))].T).T[:, :3]
    a, _ = lear.depth_image(points, CAMERA, occlusion=False)
    b, _ = lear.depth_image(world, CAMERA, cam_from_world=m, occlusion=False)
    assert (np.abs(a - b) < 1e-4).mean() > 0.99


def test_gt_flow_of_a_sideways_shift():
    # A wall 10 m ahead, shifted 0.3 m in x: every pixel moves by fx·0.3/10 = 1.8 px.
    fx, fy, cx, cy = CAMERA["params"]
    rows, cols = np.mgrid[0:48:2, 0:64:2]
    z = 10.0
    points = np.stack([(cols + 0.5 - cx) * z / fx, (rows + 0.5 - cy) * z / fy, np.full(cols.shape, z)], -1).reshape(-1, 3)
    out = lear.gt_flow(points, CAMERA, pose(t=(0.3, 0.0, 0.0)))
    flow = out["flow"]
    assert flow.shape == (48, 64, 2) and out["owners"] > 100
    valid = (flow != 0).any(-1)
    assert set(np.unique(flow[valid][:, 0])) <= {-1.0, -2.0}
    assert np.all(flow[valid][:, 1] == 0)


def test_gt_flow_is_the_owners_pixel_difference():
    # §4.5 with every point in view in both views (so the common points are all points):
    # the z-buffer and occlusion filter of each view decide the owners, and an owner of a
    # pixel in both views writes floor(gt pixel) - floor(initial pixel) at its initial pixel.
    fx, fy, cx, cy = CAMERA["params"]
    rng = np.random.default_rng(5)
    u, v, z = rng.uniform(8, 56, 1500), rng.uniform(8, 40, 1500), rng.uniform(3, 9, 1500)
    points = np.stack([(u - cx) * z / fx, (v - cy) * z / fy, z], 1).astype(np.float32)
    init_from_gt = pose(0.01, -0.015, 0.005, (0.05, -0.03, 0.02))
    init_points = (init_from_gt[:3, :3] @ points.astype(np.float64).T).T + init_from_gt[:3, 3]

    def pixels(p):
        return np.floor(fx * p[:, 0] / p[:, 2] + cx).astype(int), np.floor(fy * p[:, 1] / p[:, 2] + cy).astype(int)

    _, owner_gt = lear.depth_image(points, CAMERA)
    _, owner_init = lear.depth_image(points, CAMERA, cam_from_world=init_from_gt)
    col_gt, row_gt = pixels(points.astype(np.float64))
    col_in, row_in = pixels(init_points)
    assert np.all((col_in >= 0) & (col_in < 64) & (row_in >= 0) & (row_in < 48))
    want = np.zeros((48, 64, 2), np.float32)
    for i in range(len(points)):
        if owner_gt[row_gt[i], col_gt[i]] == i and owner_init[row_in[i], col_in[i]] == i:
            want[row_in[i], col_in[i]] = (col_gt[i] - col_in[i], row_gt[i] - row_in[i])
    out = lear.gt_flow(points, CAMERA, init_from_gt)
    assert out["common_points"] == len(points) and out["owners"] > 100
    np.testing.assert_array_equal(out["flow"], want)


def test_depth_image_equals_the_lear_binary(tmp_path, lear_bin):
    points = wall_points(3)
    src = tmp_path / "points.npy"
    np.save(src, points)
    raw = tmp_path / "depth.npy"
    fx, fy, cx, cy = CAMERA["params"]
    run([lear_bin, "depth", "--points", src, "--intrinsics", f"{fx},{fy},{cx},{cy}", "--size", "64x48", "--occlusion", "--out", tmp_path / "depth.png", "--raw", raw])
    depth, _ = lear.depth_image(points, CAMERA)
    np.testing.assert_array_equal(depth, np.load(raw))


def pnp_case(seed=0, n=60, outliers=6):
    rng = np.random.default_rng(seed)
    m = pose(0.05, -0.08, 0.02, (0.2, -0.1, 0.3))
    world = np.stack([rng.uniform(-3, 3, n), rng.uniform(-2, 2, n), rng.uniform(4, 9, n)], 1)
    cam = (m[:3, :3] @ world.T).T + m[:3, 3]
    f, cx, cy = 500.0, 320.0, 180.0
    pixels = np.stack([f * cam[:, 0] / cam[:, 2] + cx, f * cam[:, 1] / cam[:, 2] + cy], 1)
    pixels[:outliers] += 40.0
    return pixels, world, m, {"model": "SIMPLE_PINHOLE", "width": 640, "height": 360, "params": [f, cx, cy]}


def test_estimate_absolute_pose_recovers_an_exact_pose():
    pixels, world, m, camera = pnp_case()
    pose_, info = lear.estimate_absolute_pose(pixels, world, camera, {"max_reproj_error": 12.0}, {"loss_type": "HUBER", "loss_scale": 1.0})
    np.testing.assert_allclose(pose_.matrix(), m, atol=1e-8)
    np.testing.assert_allclose(pose_.Rt, m[:3], atol=1e-8)
    np.testing.assert_allclose(pose_.R @ pose_.center() + pose_.t, 0, atol=1e-8)
    assert info["num_inliers"] == 54 and not any(info["inliers"][:6]) and all(info["inliers"][6:])
    assert info["iterations"] >= 1001 and info["refinements"] >= 1
    assert abs(np.linalg.norm(pose_.q) - 1) < 1e-12


def test_poselib_defaults_and_seeds_are_deterministic():
    pixels, world, _, camera = pnp_case(1)
    noisy = pixels + np.random.default_rng(2).normal(0, 0.5, pixels.shape)
    a, ia = lear.estimate_absolute_pose(noisy, world, camera)
    b, ib = lear.estimate_absolute_pose(noisy, world, camera, {"seed": 0})
    np.testing.assert_array_equal(a.matrix(), b.matrix())
    assert ia == ib
    # PoseLib's binding sets loss_scale = 0.5 · max_reproj_error before the user's dict.
    c, _ = lear.estimate_absolute_pose(noisy, world, camera, {}, {"loss_type": "CAUCHY", "loss_scale": 6.0})
    np.testing.assert_array_equal(a.matrix(), c.matrix())
    d, _ = lear.estimate_absolute_pose(noisy, world, camera, {}, {"loss_type": "CAUCHY", "loss_scale": 1.0})
    assert not np.array_equal(a.matrix(), d.matrix())


def test_pnp_errors():
    pixels, world, _, camera = pnp_case()
    with pytest.raises(ValueError, match="unknown ransac_opt key"):
        lear.estimate_absolute_pose(pixels, world, camera, {"max_reprojection_error": 12})
    with pytest.raises(ValueError, match="shape"):
        lear.estimate_absolute_pose(pixels[:, :1], world, camera)
    with pytest.raises(ValueError, match="2D points"):
        lear.estimate_absolute_pose(pixels[:10], world, camera)
    with pytest.raises(lear.LearError, match="at least|fewer|too few|4"):
        lear.estimate_absolute_pose(pixels[:3], world[:3], camera)
    # PoseLib's keys of other estimators are accepted and change nothing.
    a, _ = lear.estimate_absolute_pose(pixels, world, camera, {"max_epipolar_error": 1.0})
    b, _ = lear.estimate_absolute_pose(pixels, world, camera)
    np.testing.assert_array_equal(a.matrix(), b.matrix())
    with pytest.raises(ValueError, match="camera model"):
        lear.estimate_absolute_pose(pixels, world, {"model": "OPENCV", "params": [1, 2, 3, 4]})
    with pytest.raises(ValueError, match="not finite"):
        lear.estimate_absolute_pose(np.where(pixels > 300, np.nan, pixels), world, camera)


def test_camera_pose_constructor():
    p = lear.CameraPose([1, 0, 0, 0], [1, 2, 3])
    np.testing.assert_array_equal(p.matrix()[:3, 3], [1, 2, 3])
    np.testing.assert_array_equal(p.center(), [-1, -2, -3])
    with pytest.raises(ValueError, match="unit quaternion"):
        lear.CameraPose([2, 0, 0, 0])
    p.t = [4, 5, 6]
    p.q = [0, 1, 0, 0]
    np.testing.assert_array_equal(p.t, [4, 5, 6])
    np.testing.assert_allclose(p.R, np.diag([1.0, -1.0, -1.0]), atol=1e-15)
