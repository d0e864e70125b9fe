"""The detector's CNN scoring path: config (cnn_dtype, workers, image_batch) and consistency
with the training images (candidate_images)."""

import dataclasses

import numpy as np
import pytest
import torch

from grasping.classifier import LeNetScorer, default_classifier, resolve_cnn_dtype
from grasping.detector import DetectorConfig, candidate_images, detect, propose
from grasping.hand import HandGeometry
from grasping.images import OcclusionMap
from grasping.synthetic import DEFAULT_CAMERA_POS, partial_box_cloud

CAMERA = DEFAULT_CAMERA_POS
CFG = DetectorConfig(num_samples=40, image_batch=32)


@pytest.fixture(scope="module")
def points():
    return partial_box_cloud(camera_pos_world=CAMERA)


def test_config_records_the_dtype_and_rejects_bad_values():
    d = DetectorConfig().to_dict()
    assert d["cnn_dtype"] == "auto" and d["workers"] == 1
    assert d["cnn_dtype_effective"] == str(resolve_cnn_dtype("auto")).removeprefix("torch.")
    with pytest.raises(ValueError, match="cnn_dtype"):
        DetectorConfig(cnn_dtype="half")
    with pytest.raises(ValueError, match="workers"):
        DetectorConfig(workers=0)


@pytest.mark.parametrize("dtype", ["float32", "bfloat16"])
def test_detect_scores_are_the_training_images_scores(points, dtype, one_torch_thread):
    cfg = dataclasses.replace(CFG, cnn_dtype=dtype)
    res = detect(points, CAMERA, cfg)
    assert len(res.grasps) == cfg.num_selected
    cloud, cands, _ = propose(points, CAMERA, cfg, HandGeometry.robotiq_2f85())
    images = candidate_images(cloud, cands, OcclusionMap(cloud.points_world, CAMERA, 0.003), cfg)
    # The same batches of image_batch images, the last one padded with blank images.
    padded = np.zeros((-(-len(images) // 32) * 32, *images.shape[1:]), np.float32)
    padded[: len(images)] = images
    scorer = LeNetScorer(default_classifier(), dtype)
    margins = torch.cat([scorer.margins(b) for b in torch.from_numpy(padded).split(32)])
    best = np.sort(margins[: len(images)].numpy())[::-1][: cfg.num_selected]
    np.testing.assert_array_equal([g.score for g in res.grasps], best)


def test_workers_change_only_the_timings(points, one_torch_thread):
    one = detect(points, CAMERA, CFG)
    two = detect(points, CAMERA, dataclasses.replace(CFG, workers=2))
    assert [g.to_dict() for g in one.grasps] == [g.to_dict() for g in two.grasps]
    assert set(two.timings) == {"preprocess", "candidates", "images", "scoring"}
    assert all(t > 0 for t in two.timings.values())
