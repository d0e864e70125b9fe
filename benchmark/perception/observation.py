"""One depth frame and its camera, as a real RealSense gives it (plus, in simulation, the
evaluation-only true object mask): the input of perception."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from benchmark.perception.sensor import CameraIntrinsics


@dataclass(frozen=True)
class Observation:
    """A depth frame and its camera.

    - `depth_m`: (H, W) float32 z-depth (m) after the sensor model, 0 = no return, row 0 = top.
    - `T_world_cam`: 4x4 pose of the MuJoCo camera frame (x right, y up, looking along -z).
    - `gt_object_mask`: (H, W) bool, pixels that see the object AND have a valid depth return, i.e.
      what a perfect segmentation of this depth image would select. Evaluation only.
    - `rgb`: (H, W, 3) uint8 colour render of the same view, or None (pictures only; slow).
    - `timings_s`: wall time of each rendering step in seconds.
    """

    depth_m: np.ndarray
    intrinsics: CameraIntrinsics
    T_world_cam: np.ndarray
    gt_object_mask: np.ndarray
    rgb: np.ndarray | None = None
    timings_s: dict[str, float] = field(default_factory=dict)

    @property
    def camera_pos_world(self) -> np.ndarray:
        return self.T_world_cam[:3, 3].copy()
