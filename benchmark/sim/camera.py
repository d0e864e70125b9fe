"""The wrist camera: one Observation (depth through the D430 model, plus evaluation-only truth).

Stage: Scene -> Observation. The depth image is what a robot would get; the ground-truth object
mask comes from MuJoCo's segmentation rendering and is only used to score segmentation.
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

from assets.kinova_gen3.robot import DEPTH_CAMERA
from benchmark.perception.observation import Observation
from benchmark.perception.sensor import CameraIntrinsics, D430Config, apply_d430_noise
from benchmark.sim.rendering import make_renderer


def camera_intrinsics(model: mujoco.MjModel, camera_id: int) -> CameraIntrinsics:
    """The pinhole that MuJoCo renders for a camera: explicit intrinsics, or square pixels from
    `fovy` when the camera has no sensor size."""
    width, height = (int(v) for v in model.cam_resolution[camera_id])
    sensor_w, sensor_h = model.cam_sensorsize[camera_id]
    if sensor_w > 0 and sensor_h > 0:
        fx_len, fy_len, px_len, py_len = (float(v) for v in model.cam_intrinsic[camera_id])
        sx, sy = width / float(sensor_w), height / float(sensor_h)
        cx, cy = width / 2 + px_len * sx, height / 2 + py_len * sy
        return CameraIntrinsics(width, height, fx_len * sx, fy_len * sy, cx, cy)
    return CameraIntrinsics.from_fovy(width, height, float(model.cam_fovy[camera_id]))


class DepthCamera:
    """Renders the wrist D430 of a compiled scene. One per model; call `close()` at the end."""

    def __init__(
        self,
        model: mujoco.MjModel,
        sensor: D430Config | None = None,
        camera: str = DEPTH_CAMERA,
    ) -> None:
        self.model = model
        self.camera_id = model.cam(camera).id
        width, height = (int(v) for v in model.cam_resolution[self.camera_id])
        self.sensor = sensor or D430Config(width=width, height=height)
        if (self.sensor.width, self.sensor.height) != (width, height):
            raise ValueError(
                f"sensor is {self.sensor.width}x{self.sensor.height} but camera {camera!r} renders "
                f"{width}x{height}: build the robot with a matching DepthCameraSpec"
            )
        self.intrinsics = camera_intrinsics(model, self.camera_id)
        if abs(self.intrinsics.fx - self.sensor.focal_px) > 1e-3 * self.sensor.focal_px:
            raise ValueError(
                f"sensor model assumes f_px = {self.sensor.focal_px:.1f} but camera {camera!r} "
                f"renders fx = {self.intrinsics.fx:.1f}: give both the same horizontal FOV"
            )
        self._renderer = make_renderer(model, height, width)

    def T_world_cam(self, data: mujoco.MjData) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = data.cam_xmat[self.camera_id].reshape(3, 3)
        T[:3, 3] = data.cam_xpos[self.camera_id]
        return T

    def render_depth_ideal(self, data: mujoco.MjData) -> np.ndarray:
        """Noise-free z-depth (m); pixels at the far plane (nothing hit) are set to 0."""
        self._renderer.enable_depth_rendering()
        self._renderer.update_scene(data, camera=self.camera_id)
        depth = self._renderer.render().astype(np.float32)
        self._renderer.disable_depth_rendering()
        far = self.model.vis.map.zfar * self.model.stat.extent
        depth[depth >= 0.999 * far] = 0.0
        return depth

    def render_geom_ids(self, data: mujoco.MjData) -> np.ndarray:
        """(H, W) int id of the geom seen at each pixel, -1 where none."""
        self._renderer.enable_segmentation_rendering()
        self._renderer.update_scene(data, camera=self.camera_id)
        seg = self._renderer.render()
        self._renderer.disable_segmentation_rendering()
        ids = seg[..., 0].copy()
        ids[seg[..., 1] != int(mujoco.mjtObj.mjOBJ_GEOM)] = -1
        return ids

    def render_rgb(self, data: mujoco.MjData) -> np.ndarray:
        self._renderer.update_scene(data, camera=self.camera_id)
        return self._renderer.render().copy()

    def observe(
        self,
        data: mujoco.MjData,
        object_geom_ids: np.ndarray,
        rng: np.random.Generator,
        with_rgb: bool = False,
    ) -> Observation:
        """Render depth, apply the sensor model with `rng`, and the evaluation-only object mask."""
        t0 = time.perf_counter()
        ideal = self.render_depth_ideal(data)
        t1 = time.perf_counter()
        depth_m = apply_d430_noise(ideal, self.sensor, rng)
        t2 = time.perf_counter()
        gt_mask = np.isin(self.render_geom_ids(data), object_geom_ids) & (depth_m > 0.0)
        t3 = time.perf_counter()
        rgb = self.render_rgb(data) if with_rgb else None
        timings = {"render_depth": t1 - t0, "sensor_model": t2 - t1, "render_gt_mask": t3 - t2}
        if with_rgb:
            timings["render_rgb"] = time.perf_counter() - t3
        return Observation(depth_m, self.intrinsics, self.T_world_cam(data), gt_mask, rgb, timings)

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self) -> DepthCamera:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
