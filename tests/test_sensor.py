"""Tests for benchmark.perception.sensor: intrinsics, the D430 noise model, depth <-> points
conventions."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from benchmark.perception.sensor import (
    CameraIntrinsics,
    D430Config,
    apply_d430_noise,
    camera_to_pixels,
    depth_to_cloud,
    depth_to_points,
    look_at,
    pixels_to_camera,
    project_points,
    rms_error_m,
)

CFG = D430Config()
# No band, no dropout: a flat image then measures the Gaussian part alone.
PLAIN = replace(CFG, left_band=False, edge_dropout_prob=0.0)


def _pose(rx_deg: float, rz_deg: float, t: tuple[float, float, float]) -> np.ndarray:
    """A non-trivial T_world_cam: rotation about x then z, then a translation."""
    ax, az = math.radians(rx_deg), math.radians(rz_deg)
    rot_x = np.array([[1, 0, 0], [0, math.cos(ax), -math.sin(ax)], [0, math.sin(ax), math.cos(ax)]])
    rot_z = np.array([[math.cos(az), -math.sin(az), 0], [math.sin(az), math.cos(az), 0], [0, 0, 1]])
    T = np.eye(4)
    T[:3, :3] = rot_z @ rot_x
    T[:3, 3] = t
    return T


def test_intrinsics_from_fov_match_d430_numbers() -> None:
    K = CFG.intrinsics
    assert K.fx == pytest.approx(0.5 * 848 / math.tan(math.radians(43.5)))
    assert K.fx == pytest.approx(CFG.focal_px)
    assert (K.cx, K.cy) == (424.0, 240.0)
    assert K.fovx_deg == pytest.approx(87.0)
    assert K.fovy_deg == pytest.approx(58.0)
    square = CameraIntrinsics.from_fovy(848, 480, 58.0)
    assert square.fx == square.fy == pytest.approx(K.fy)
    assert square.fovx_deg > 87.0  # square pixels at 58 deg vertical see wider than 87 deg


def test_bad_intrinsics_and_config_raise() -> None:
    with pytest.raises(ValueError, match="fovy|hfov"):
        CameraIntrinsics.from_fov(848, 480, 180.0, 58.0)
    with pytest.raises(ValueError, match="noise"):
        D430Config(noise="dex")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="min_range_m"):
        D430Config(min_range_m=4.0, max_range_m=3.0)


def test_rms_formula_matches_intel_reference_values() -> None:
    # shared/reference: about 0.3 mm at 0.3 m and 1 mm at 0.5 m.
    assert rms_error_m(0.3, CFG) == pytest.approx(0.3**2 * 0.08 / (CFG.focal_px * 0.05))
    assert 0.25e-3 < rms_error_m(0.3, CFG) < 0.35e-3
    assert 0.8e-3 < rms_error_m(0.5, CFG) < 1.0e-3


@pytest.mark.parametrize(
    ("depth", "quantised"), [(0.3, False), (0.5, False), (1.0, True), (2.0, True)]
)
def test_noise_std_matches_rms_formula(depth: float, quantised: bool) -> None:
    # Below ~1 m the 1 mm quantisation (std 0.29 mm) would dominate, so test it off there.
    cfg = PLAIN if quantised else replace(PLAIN, quantisation_m=0.0)
    out = apply_d430_noise(np.full(cfg.intrinsics.shape, depth), cfg, np.random.default_rng(3))
    expected = math.sqrt(rms_error_m(depth, cfg) ** 2 + (cfg.quantisation_m**2) / 12.0)
    assert np.all(out > 0)
    assert out.std() == pytest.approx(expected, rel=0.05)
    assert out.mean() == pytest.approx(depth, abs=1e-4)


def test_quantisation_rounds_to_millimetres() -> None:
    out = apply_d430_noise(np.full(CFG.intrinsics.shape, 0.7), PLAIN, np.random.default_rng(0))
    np.testing.assert_allclose(out * 1000.0, np.round(out * 1000.0), atol=1e-9)


@pytest.mark.parametrize("noise", ["d430", "none"])
def test_range_limits_and_no_return_give_zero(noise: str) -> None:
    cfg = replace(PLAIN, noise=noise)
    depth = np.full(cfg.intrinsics.shape, 1.0)
    depth[:, :100] = 0.05  # closer than min range
    depth[:, 100:200] = 5.0  # beyond max range
    depth[:, 200:210] = np.inf
    depth[:, 210:220] = np.nan
    depth[:, 220:230] = 0.0
    out = apply_d430_noise(depth, cfg, np.random.default_rng(0))
    assert np.all(out[:, :230] == 0.0)
    assert np.all(out[:, 230:] > 0.9)


def test_noise_none_is_the_ideal_depth() -> None:
    depth = np.random.default_rng(1).uniform(0.3, 2.0, CFG.intrinsics.shape)
    out = apply_d430_noise(depth, replace(CFG, noise="none"), np.random.default_rng(0))
    np.testing.assert_array_equal(out, depth)


def test_same_seed_same_output_other_seed_differs() -> None:
    depth = np.full(CFG.intrinsics.shape, 0.8)
    depth[200:300, 400:500] = 0.5
    a = apply_d430_noise(depth, CFG, np.random.default_rng(7))
    b = apply_d430_noise(depth, CFG, np.random.default_rng(7))
    c = apply_d430_noise(depth, CFG, np.random.default_rng(8))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


@pytest.mark.parametrize("width_px", [1, 3])
def test_edge_dropout_only_next_to_depth_jumps(width_px: int) -> None:
    cfg = replace(CFG, left_band=False, edge_width_px=width_px, edge_dropout_prob=0.5)
    depth = np.full(cfg.intrinsics.shape, 0.6)
    depth[:, 500:] = 0.9  # a vertical step at column 500
    depth[:, 700:] = 0.905  # below the 2 cm threshold: not an edge
    out = apply_d430_noise(depth, cfg, np.random.default_rng(0))
    dropped_cols = np.unique(np.nonzero(out == 0.0)[1])
    assert set(dropped_cols) == set(range(500 - width_px, 500 + width_px))
    # About half of the edge pixels are dropped.
    frac = np.mean(out[:, 500 - width_px : 500 + width_px] == 0.0)
    assert 0.4 < frac < 0.6


def test_left_band_width_is_disparity_at_the_depth() -> None:
    cfg = replace(CFG, edge_dropout_prob=0.0)
    for z in (0.3, 0.5, 1.0):
        out = apply_d430_noise(np.full(cfg.intrinsics.shape, z), cfg, np.random.default_rng(0))
        band = math.ceil(cfg.focal_px * cfg.baseline_m / z - 0.5)
        assert np.all(out[:, :band] == 0.0)
        assert np.all(out[:, band:] > 0.0)


def test_noise_rejects_wrong_image_shape() -> None:
    with pytest.raises(ValueError, match="sensor resolution"):
        apply_d430_noise(np.ones((240, 424)), CFG, np.random.default_rng(0))


def test_pixel_convention_x_right_y_up_z_backward() -> None:
    K = CFG.intrinsics
    # The image centre (between the four middle pixels) is straight ahead along -z.
    u, v, z = camera_to_pixels(np.array([[0.0, 0.0, -2.0]]), K)
    assert (u[0], v[0], z[0]) == pytest.approx((423.5, 239.5, 2.0))
    # +x (right) goes to larger columns, +y (up) to smaller rows (row 0 is the top).
    u, v, _ = camera_to_pixels(np.array([[0.1, 0.0, -1.0], [0.0, 0.1, -1.0]]), K)
    assert u[0] == pytest.approx(423.5 + 0.1 * K.fx) and v[0] == pytest.approx(239.5)
    assert v[1] == pytest.approx(239.5 - 0.1 * K.fy) and u[1] == pytest.approx(423.5)
    # The top-left pixel's centre looks up and to the left, at half a pixel from the corner.
    p = pixels_to_camera(np.array([0]), np.array([0]), np.array([1.0]), K)[0]
    assert p == pytest.approx([-(K.cx - 0.5) / K.fx, (K.cy - 0.5) / K.fy, -1.0])


def test_look_at_centres_the_target_with_image_up_towards_world_up() -> None:
    K = CFG.intrinsics
    eye, target = np.array([0.3, 0.1, 0.5]), np.array([0.6, 0.0, 0.05])
    T = look_at(eye, target)
    R = T[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    u, v, z = project_points(target[None], K, T)
    assert (u[0], v[0], z[0]) == pytest.approx(
        (K.cx - 0.5, K.cy - 0.5, np.linalg.norm(target - eye))
    )
    assert abs(R[2, 0]) < 1e-12 and R[2, 1] > 0  # image x horizontal, image up towards +z
    # Rolled a quarter turn about the optical axis: image right is the unrolled image up.
    rolled = look_at(eye, target, math.pi / 2)
    np.testing.assert_allclose(rolled[:3, 0], R[:, 1], atol=1e-12)
    np.testing.assert_allclose(rolled[:3, 2], R[:, 2], atol=1e-12)


@pytest.mark.parametrize("dz", [-0.7, 0.7])
def test_look_at_straight_down_or_up_is_a_proper_rotation(dz: float) -> None:
    eye = np.array([0.5, 0.0, 0.8])
    T = look_at(eye, eye + [0.0, 0.0, dz])
    R = T[:3, :3]
    assert np.all(np.isfinite(T))
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(-R[:, 2], [0.0, 0.0, np.sign(dz)], atol=1e-12)
    np.testing.assert_allclose(R[:, 0], [1.0, 0.0, 0.0], atol=1e-12)  # image right: world +x


def test_depth_image_round_trip_with_pose() -> None:
    K = CFG.intrinsics
    T = _pose(-120.0, 30.0, (0.3, -0.2, 0.6))
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.2, 2.5, K.shape)
    depth[rng.random(K.shape) < 0.3] = 0.0  # holes are skipped
    points, pix = depth_to_points(depth, K, T)
    assert points.shape == (np.count_nonzero(depth), 3) and points.dtype == np.float64
    np.testing.assert_array_equal(pix, np.flatnonzero(depth.reshape(-1) > 0))
    u, v, z = project_points(points, K, T)
    np.testing.assert_allclose(u, pix % K.width, atol=1e-9)
    np.testing.assert_allclose(v, pix // K.width, atol=1e-9)
    np.testing.assert_allclose(z, depth.reshape(-1)[pix], rtol=1e-12)


def test_world_points_round_trip_through_a_depth_image() -> None:
    K = CFG.intrinsics
    T = _pose(160.0, -45.0, (-0.1, 0.4, 0.5))
    rng = np.random.default_rng(1)
    # Known world points on pixel centres: the camera-frame rays of chosen pixels at chosen depths.
    u_pix, v_pix = rng.integers(0, K.width, 300), rng.integers(0, K.height, 300)
    flat = np.unique(v_pix * K.width + u_pix)
    zs = rng.uniform(0.3, 2.0, len(flat))
    cam = pixels_to_camera(flat % K.width, flat // K.width, zs, K)
    world = cam @ T[:3, :3].T + T[:3, 3]
    u, v, z = project_points(world, K, T)
    depth = np.zeros(K.shape)
    depth[np.round(v).astype(int), np.round(u).astype(int)] = z
    cloud = depth_to_cloud(depth, K, T)
    np.testing.assert_array_equal(cloud.pixel_index, flat)
    scale = np.abs(world).max()
    assert np.abs(cloud.points_world - world).max() < 1e-9 * scale
    np.testing.assert_array_equal(cloud.camera_pos_world, T[:3, 3])
    assert cloud.image_shape == K.shape


def test_depth_to_points_rejects_bad_inputs() -> None:
    K = CFG.intrinsics
    with pytest.raises(ValueError, match="intrinsics"):
        depth_to_points(np.ones((10, 10)), K, np.eye(4))
    with pytest.raises(ValueError, match="4x4"):
        depth_to_points(np.ones(K.shape), K, np.eye(3))


def test_back_projection_matches_a_mujoco_render() -> None:
    """The conventions hold for a real MuJoCo render with the D430 intrinsics (87 x 58 deg)."""
    mujoco = pytest.importorskip("mujoco")
    K = CFG.intrinsics
    xml = f"""
    <mujoco>
      <visual><global offwidth="{K.width}" offheight="{K.height}"/></visual>
      <worldbody>
        <geom type="plane" size="2 2 0.01"/>
        <geom type="box" pos="0.2 0.1 0.05" size="0.03 0.05 0.05"/>
        <camera name="wrist" pos="0.1 -0.3 0.6" xyaxes="1 0.2 0 -0.1 0.6 0.8"
                resolution="{K.width} {K.height}" focalpixel="{K.fx} {K.fy}"
                sensorsize="{K.width * 1e-5} {K.height * 1e-5}"/>
      </worldbody>
    </mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    renderer = mujoco.Renderer(model, K.height, K.width)
    try:
        renderer.enable_depth_rendering()
        renderer.update_scene(data, camera="wrist")
        depth = renderer.render().astype(np.float64)  # row 0 is already the top
    finally:
        renderer.close()
    depth[depth >= 0.999 * model.vis.map.zfar * model.stat.extent] = 0.0  # far plane: no return
    T = np.eye(4)
    T[:3, :3] = data.cam_xmat[0].reshape(3, 3)
    T[:3, 3] = data.cam_xpos[0]
    points, _ = depth_to_points(depth, K, T)
    on_table = np.abs(points[:, 2]) < 1e-3
    in_box = np.all(np.abs(points - [0.2, 0.1, 0.05]) < [0.031, 0.051, 0.051], axis=1)
    assert np.all(on_table | in_box)
    assert in_box.sum() > 2000  # the box is in view, and where the projection says it is
    u, v, z = project_points(np.array([[0.2, 0.1, 0.1]]), K, T)  # centre of the box top
    assert depth[round(v[0]), round(u[0])] == pytest.approx(z[0], abs=2e-3)
