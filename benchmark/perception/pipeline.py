"""Observation -> object cloud: back-projection and segmentation, scored against the GT mask.

Stage: Observation -> PointCloud (object points, world frame, with the camera position).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from benchmark.perception.observation import Observation
from benchmark.perception.segmentation import (
    SegmentationConfig,
    SegmentationResult,
    mask_from_indices,
    mask_iou,
    segment_object,
)
from benchmark.perception.sensor import PointCloud, depth_to_cloud


@dataclass(frozen=True)
class Perception:
    """The scene cloud, the segmented object cloud and how well segmentation matched the truth."""

    scene_cloud: PointCloud
    segmentation: SegmentationResult
    segmentation_iou: float
    timings_s: dict[str, float]

    @property
    def object_cloud(self) -> PointCloud:
        return self.segmentation.object_cloud


def perceive(
    observation: Observation, config: SegmentationConfig, rng: np.random.Generator
) -> Perception:
    """Back-project the depth image and segment the object without ground truth.

    The IoU compares the pixels of the segmented points with `observation.gt_object_mask`.
    """
    t0 = time.perf_counter()
    cloud = depth_to_cloud(observation.depth_m, observation.intrinsics, observation.T_world_cam)
    t1 = time.perf_counter()
    segmentation = segment_object(cloud, config, rng)
    t2 = time.perf_counter()
    pred_mask = mask_from_indices(segmentation.object_cloud.pixels(), observation.depth_m.shape)
    iou = mask_iou(pred_mask, observation.gt_object_mask)
    return Perception(cloud, segmentation, iou, {"cloud": t1 - t0, "segmentation": t2 - t1})
