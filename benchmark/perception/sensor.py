"""Wrist depth sensor model: pinhole intrinsics, RealSense D430 noise, depth -> world points.

Pure numpy/scipy (no mujoco import), so the same code runs on rendered and on real depth images.

Conventions (used by every function here):

- Depth images are ``depth_m[v, u]`` (H x W), linear z-depth in meters along the optical axis
  (what ``mujoco.Renderer`` returns with depth rendering on); row ``v = 0`` is the TOP of the image
  and column ``u = 0`` the LEFT. ``mujoco.Renderer.render()`` (classic renderer on EGL, OSMesa or
  GLFW) already flips the OpenGL buffer, so its output has this order as it is: do not flip again.
- Invalid depth (no return) is ``0.0``, as in RealSense images; inputs may also use inf or nan.
- Pixel ``(u, v)`` covers ``[u, u + 1) x [v, v + 1)`` in continuous image coordinates, so its
  centre is at ``(u + 0.5, v + 0.5)``; a centred principal point is ``(cx, cy) = (W / 2, H / 2)``.
- The camera frame is MuJoCo's (OpenGL) camera frame: x right, y up, z BACKWARD (the camera looks
  along -z). A pixel with depth ``Z > 0`` is the point
  ``((u + 0.5 - cx) / fx * Z, -(v + 0.5 - cy) / fy * Z, -Z)``.
- ``T_world_cam`` is the 4x4 pose of that camera frame in the world (maps camera coordinates to
  world coordinates); in MuJoCo it is ``[[data.cam_xmat.reshape(3, 3), data.cam_xpos], [0, 1]]``;
  ``look_at`` builds one from an eye point and a target.
- To render these intrinsics (non-square pixels, 87 x 58 deg) in MuJoCo, give the camera
  ``resolution="W H" focalpixel="fx fy" sensorsize="..."`` (any sensor size with the image's
  aspect ratio); a camera with only ``fovy`` has square pixels: ``CameraIntrinsics.from_fovy``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy import ndimage


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics in pixels (focal lengths fx, fy; principal point cx, cy; image size)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"image size must be positive, got {self.width}x{self.height}")
        if self.fx <= 0 or self.fy <= 0:
            raise ValueError(
                f"focal lengths must be positive pixels, got fx={self.fx} fy={self.fy}"
            )

    @classmethod
    def from_fov(
        cls, width: int, height: int, hfov_deg: float, vfov_deg: float
    ) -> CameraIntrinsics:
        """Centred pinhole with the given full horizontal/vertical fields of view (degrees)."""
        for name, fov in (("hfov_deg", hfov_deg), ("vfov_deg", vfov_deg)):
            if not 0.0 < fov < 180.0:
                raise ValueError(f"{name} must be in (0, 180) degrees, got {fov}")
        fx = 0.5 * width / math.tan(math.radians(hfov_deg) / 2.0)
        fy = 0.5 * height / math.tan(math.radians(vfov_deg) / 2.0)
        return cls(width, height, fx, fy, width / 2.0, height / 2.0)

    @classmethod
    def from_fovy(cls, width: int, height: int, fovy_deg: float) -> CameraIntrinsics:
        """Square pixels from a vertical FOV: what a MuJoCo camera with only ``fovy`` renders."""
        fy = 0.5 * height / math.tan(math.radians(fovy_deg) / 2.0)
        return cls(width, height, fy, fy, width / 2.0, height / 2.0)

    @property
    def shape(self) -> tuple[int, int]:
        """Image shape (H, W) of depth images taken with these intrinsics."""
        return (self.height, self.width)

    @property
    def fovx_deg(self) -> float:
        """Full horizontal field of view in degrees (for a centred principal point)."""
        return math.degrees(2.0 * math.atan(0.5 * self.width / self.fx))

    @property
    def fovy_deg(self) -> float:
        """Full vertical field of view in degrees (MuJoCo's camera ``fovy`` for square pixels)."""
        return math.degrees(2.0 * math.atan(0.5 * self.height / self.fy))


@dataclass(frozen=True)
class PointCloud:
    """Points in the world frame with the camera that saw them.

    ``pixel_index`` (optional) is the row-major flat index ``v * W + u`` (row 0 = top) of the depth
    pixel each point came from, and ``image_shape`` the (H, W) of that image.
    """

    points_world: np.ndarray
    camera_pos_world: np.ndarray
    pixel_index: np.ndarray | None = None
    image_shape: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        pts = np.asarray(self.points_world)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise ValueError(f"points_world must be (N, 3), got shape {pts.shape}")
        if np.asarray(self.camera_pos_world).shape != (3,):
            raise ValueError("camera_pos_world must be a (3,) position in meters")
        if self.pixel_index is not None and len(self.pixel_index) != len(pts):
            raise ValueError(
                f"pixel_index has {len(self.pixel_index)} entries for {len(pts)} points"
            )

    def __len__(self) -> int:
        return len(self.points_world)

    def pixels(self) -> np.ndarray:
        """`pixel_index`, which a cloud back-projected from a depth image always has."""
        if self.pixel_index is None:
            raise ValueError("this cloud has no pixel indices: it was not made from a depth image")
        return self.pixel_index

    def subset(self, keep: np.ndarray) -> PointCloud:
        """The points selected by a boolean mask or an index array, with their pixel indices."""
        pix = None if self.pixel_index is None else self.pixel_index[keep]
        return PointCloud(self.points_world[keep], self.camera_pos_world, pix, self.image_shape)


@dataclass(frozen=True)
class D430Config:
    """Intel RealSense D430 depth module at 848x480 (Intel's recommended D43x resolution).

    Defaults come from Intel's datasheet and depth-tuning whitepaper (see
    shared/reference/simulation-setup.md):

    - ``min_range_m``: the D4 ASIC searches 126 disparities, so MinZ = f_px * baseline / 126 px.
      That gives 0.27 m at 1280x720 (Intel quotes ~0.28 m) and 0.177 m at 848x480: 0.175 m here.
    - ``max_range_m``: 3 m, the top of Intel's ideal range (the RMS error there is already ~3 cm).
    - ``edge_*``: depth edges (a jump larger than ``edge_threshold_m`` between 4-neighbours) lose
      pixels within ``edge_width_px`` with probability ``edge_dropout_prob``: the holes that stereo
      matching leaves at occlusion boundaries.
    - ``left_band``: the depth image is registered to the left imager; a point at depth Z seen at
      column u appears in the right imager at u - f_px * baseline / Z, so columns with
      ``u + 0.5 < f_px * baseline / Z`` have no match and are invalid (74 px at 0.3 m, 45 at 0.5 m).
    - ``noise``: "d430" applies the whole model; "none" gives the ideal depth with only the range
      limits (no noise, no quantisation, no dropout, no band).
    """

    width: int = 848
    height: int = 480
    hfov_deg: float = 87.0
    vfov_deg: float = 58.0
    min_range_m: float = 0.175
    max_range_m: float = 3.0
    subpixel: float = 0.08
    baseline_m: float = 0.050
    quantisation_m: float = 0.001
    edge_threshold_m: float = 0.02
    edge_width_px: int = 1
    edge_dropout_prob: float = 0.5
    left_band: bool = True
    noise: Literal["d430", "none"] = "d430"

    def __post_init__(self) -> None:
        if self.noise not in ("d430", "none"):
            raise ValueError(f'noise must be "d430" or "none", got {self.noise!r}')
        if not 0.0 <= self.min_range_m < self.max_range_m:
            raise ValueError(
                f"need 0 <= min_range_m < max_range_m, got {self.min_range_m}, {self.max_range_m}"
            )
        if not 0.0 <= self.edge_dropout_prob <= 1.0:
            raise ValueError(f"edge_dropout_prob must be in [0, 1], got {self.edge_dropout_prob}")
        if self.quantisation_m < 0.0 or self.edge_width_px < 0:
            raise ValueError("quantisation_m and edge_width_px must be >= 0 (0 turns them off)")

    @property
    def intrinsics(self) -> CameraIntrinsics:
        """Centred pinhole intrinsics of the depth stream."""
        return CameraIntrinsics.from_fov(self.width, self.height, self.hfov_deg, self.vfov_deg)

    @property
    def focal_px(self) -> float:
        """Focal length in pixels, f_px = 0.5 * width / tan(HFOV / 2) (Intel's formula)."""
        return 0.5 * self.width / math.tan(math.radians(self.hfov_deg) / 2.0)


# The depth noise of a world (benchmark.sim.world.WorldConfig.noise, `bench run --depth-noise`):
# none, the D430 model (Intel's whitepaper, 0.08 px subpixel), and the same model at the
# datasheet's RMS bound (datasheet_subpixel).
DepthNoise = Literal["none", "d430", "d430-worst"]
DEPTH_NOISES: tuple[str, ...] = ("none", "d430", "d430-worst")

# Intel's D400-series datasheet bounds the depth RMS error at 2% of the distance at 2 m (the
# D430's "< 2% at 2 m", shared/reference/simulation-setup.md): the error model's worst case.
DATASHEET_RMS_FRACTION = 0.02
DATASHEET_RMS_AT_M = 2.0


def datasheet_subpixel(cfg: D430Config) -> float:
    """The subpixel (px) at which rms_error_m reaches the datasheet's bound, 2% at 2 m: 0.22 px
    at 848x480, 2.8 times the whitepaper's well-textured 0.08 px."""
    return DATASHEET_RMS_FRACTION * cfg.focal_px * cfg.baseline_m / DATASHEET_RMS_AT_M


def rms_error_m(depth_m: np.ndarray | float, cfg: D430Config) -> np.ndarray | float:
    """Depth RMS error in meters at z-depth ``depth_m``: Z^2 * subpixel / (f_px * baseline)."""
    return np.square(depth_m) * cfg.subpixel / (cfg.focal_px * cfg.baseline_m)


def _valid_depth(depth_m: np.ndarray) -> np.ndarray:
    """Pixels with a finite, positive depth."""
    return np.isfinite(depth_m) & (depth_m > 0.0)


def _edge_mask(depth_m: np.ndarray, threshold_m: float, width_px: int) -> np.ndarray:
    """Pixels within ``width_px`` of a jump > ``threshold_m`` between 4-neighbours.

    No-return pixels count as infinitely far, so the silhouette against empty background is an edge.
    """
    z = np.where(_valid_depth(depth_m), depth_m, np.inf)
    with np.errstate(invalid="ignore"):  # inf - inf between two no-return pixels: not an edge
        jump_u = np.abs(np.diff(z, axis=1)) > threshold_m
        jump_v = np.abs(np.diff(z, axis=0)) > threshold_m
    edge = np.zeros(z.shape, dtype=bool)
    edge[:, :-1] |= jump_u
    edge[:, 1:] |= jump_u
    edge[:-1, :] |= jump_v
    edge[1:, :] |= jump_v
    if width_px > 1:
        edge = ndimage.binary_dilation(edge, iterations=width_px - 1)
    return edge


def apply_d430_noise(depth_m: np.ndarray, cfg: D430Config, rng: np.random.Generator) -> np.ndarray:
    """Turn an ideal z-depth image (H x W, meters, row 0 = top) into a D430-like measurement.

    Steps for ``cfg.noise == "d430"``: per-pixel Gaussian noise with std ``rms_error_m(Z)``,
    rounding to ``cfg.quantisation_m`` (0 = off), range limits, the left invalid band and random
    dropout at depth edges. ``0``, ``inf`` and ``nan`` in the input mean no return. Returns
    float64 meters with invalid pixels = 0.0. Deterministic for a given ``rng`` state.
    """
    depth = np.asarray(depth_m, dtype=np.float64)
    if depth.shape != (cfg.height, cfg.width):
        raise ValueError(
            f"depth_m has shape {depth.shape}, the config expects (H, W) = "
            f"({cfg.height}, {cfg.width}): render at the sensor resolution"
        )
    valid = _valid_depth(depth)
    if cfg.noise == "none":
        out = np.where(valid, depth, 0.0)
        out[(out < cfg.min_range_m) | (out > cfg.max_range_m)] = 0.0
        return out

    true_z = np.where(valid, depth, 0.0)
    out = true_z + rng.standard_normal(depth.shape) * rms_error_m(true_z, cfg)
    if cfg.quantisation_m > 0.0:
        out = np.round(out / cfg.quantisation_m) * cfg.quantisation_m
    invalid = ~valid | (out < cfg.min_range_m) | (out > cfg.max_range_m)
    if cfg.left_band:
        u_centre = np.arange(cfg.width) + 0.5
        with np.errstate(divide="ignore"):
            disparity_px = cfg.focal_px * cfg.baseline_m / true_z
        invalid |= u_centre[None, :] < disparity_px
    if cfg.edge_dropout_prob > 0.0 and cfg.edge_width_px > 0:
        edge = _edge_mask(depth, cfg.edge_threshold_m, cfg.edge_width_px)
        invalid |= edge & (rng.random(depth.shape) < cfg.edge_dropout_prob)
    out[invalid] = 0.0
    return out


def pixels_to_camera(
    u: np.ndarray, v: np.ndarray, depth_m: np.ndarray, K: CameraIntrinsics
) -> np.ndarray:
    """Back-project pixels to (N, 3) points in the MuJoCo camera frame (x right, y up, z backward).

    ``u`` (column) and ``v`` (row, 0 = top) are pixel indices, integer or fractional, with the pixel
    centre at ``u + 0.5``; ``depth_m`` is the z-depth in meters (> 0, in front of the camera).
    """
    z = np.asarray(depth_m, dtype=np.float64)
    x = (np.asarray(u, dtype=np.float64) + 0.5 - K.cx) / K.fx * z
    y = (K.cy - np.asarray(v, dtype=np.float64) - 0.5) / K.fy * z
    return np.stack([x, y, -z], axis=-1)


def camera_to_pixels(
    points_cam: np.ndarray, K: CameraIntrinsics
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Project (N, 3) camera-frame points to fractional pixel indices ``(u, v)`` and z-depth (m).

    Inverse of :func:`pixels_to_camera`; ``round(u)``, ``round(v)`` is the pixel whose centre is
    nearest. Points behind the camera get depth <= 0 and meaningless pixels.
    """
    p = np.asarray(points_cam, dtype=np.float64)
    z = -p[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = K.fx * p[:, 0] / z + K.cx - 0.5
        v = K.cy - K.fy * p[:, 1] / z - 0.5
    return u, v, z


def look_at(eye: np.ndarray, target: np.ndarray, roll_rad: float = 0.0) -> np.ndarray:
    """4x4 ``T_world_cam`` of a camera in this module's frame (x right, y up, looking along -z) at
    ``eye`` looking at ``target`` (world, m): image up as close to world +z as possible, then
    rolled by ``roll_rad`` about the optical axis. Looking straight down or up, where no image up
    is closest to +z, image right is world +x."""
    forward = np.asarray(target, float) - np.asarray(eye, float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    if np.linalg.norm(right) < 1e-6:  # along the vertical: any horizontal right works
        right = np.array([1.0, 0.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    c, s = math.cos(roll_rad), math.sin(roll_rad)
    right, up = c * right + s * up, -s * right + c * up
    T = np.eye(4)
    T[:3, :3] = np.column_stack([right, up, -forward])
    T[:3, 3] = eye
    return T


def _check_pose(T: np.ndarray, name: str) -> np.ndarray:
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        raise ValueError(f"{name} must be a 4x4 homogeneous transform, got shape {T.shape}")
    return T


def depth_to_points(
    depth_m: np.ndarray, K: CameraIntrinsics, T_world_cam: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Back-project every valid pixel (finite depth > 0) of ``depth_m`` (H x W, row 0 = top).

    Returns ``(points_world (N, 3) float64, pixel_index (N,) int64)`` where ``pixel_index`` is the
    row-major flat index ``v * W + u``. ``T_world_cam`` is the 4x4 pose of the MuJoCo camera frame.
    """
    if depth_m.shape != K.shape:
        raise ValueError(
            f"depth_m has shape {depth_m.shape} but the intrinsics are (H, W) = {K.shape}"
        )
    T = _check_pose(T_world_cam, "T_world_cam")
    flat = depth_m.reshape(-1)
    with np.errstate(invalid="ignore"):
        pixel_index = np.flatnonzero(np.isfinite(flat) & (flat > 0.0))
    v, u = np.divmod(pixel_index, K.width)
    z = flat[pixel_index].astype(np.float64)
    # The camera ray is separable, (x(u), y(v), -1) per unit depth: rotate the per-column and
    # per-row parts once (H + W rays) and gather, instead of a (N, 3) product per pixel.
    x_of_u = pixels_to_camera(np.arange(K.width), np.zeros(K.width), np.ones(K.width), K)[:, 0]
    y_of_v = pixels_to_camera(np.zeros(K.height), np.arange(K.height), np.ones(K.height), K)[:, 1]
    R, t = T[:3, :3], T[:3, 3]
    ray_u = R[:, 0:1] * x_of_u  # (3, W)
    ray_v = R[:, 1:2] * y_of_v - R[:, 2:3]  # (3, H)
    points_world = np.empty((len(z), 3))
    for k in range(3):
        points_world[:, k] = t[k] + z * (ray_u[k][u] + ray_v[k][v])
    return points_world, pixel_index


def project_points(
    points_world: np.ndarray, K: CameraIntrinsics, T_world_cam: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Project (N, 3) world points to fractional pixel indices ``(u, v)`` and z-depth in meters."""
    T = _check_pose(T_world_cam, "T_world_cam")
    points_cam = (np.asarray(points_world, dtype=np.float64) - T[:3, 3]) @ T[:3, :3]
    return camera_to_pixels(points_cam, K)


def depth_to_cloud(depth_m: np.ndarray, K: CameraIntrinsics, T_world_cam: np.ndarray) -> PointCloud:
    """:func:`depth_to_points` packed as a :class:`PointCloud` with the camera position."""
    points_world, pixel_index = depth_to_points(depth_m, K, T_world_cam)
    T = np.asarray(T_world_cam, dtype=np.float64)
    return PointCloud(points_world, T[:3, 3].copy(), pixel_index, K.shape)
