"""The detector's batching shortcuts give the same images and scores as the plain path."""

import numpy as np
import pytest
import torch

from grasping.candidates import CandidateSettings, generate_candidates
from grasping.classifier import LeNet, LeNetScorer
from grasping.hand import HandGeometry
from grasping.images import OcclusionMap, sparse_grasp_images
from grasping.preprocess import preprocess
from grasping.synthetic import partial_box_cloud


@pytest.fixture(scope="module")
def images():
    camera = np.array([0.45, 0.25, 0.45])
    cloud = preprocess(partial_box_cloud(camera_pos_world=camera), camera)
    cands, _ = generate_candidates(
        cloud,
        HandGeometry.robotiq_2f85(),
        CandidateSettings(num_samples=40),
        np.random.default_rng(1),
    )
    assert len(cands) > 40
    occ = OcclusionMap(cloud.points_world, camera, 0.003)
    return sparse_grasp_images(cloud, cands, occ, 15, rng=np.random.default_rng(2))


def test_images_slices_equal_the_dense_slices(images):
    dense = images.dense()
    for start, stop in ((0, 7), (7, 32), (30, len(dense) + 5), (len(dense), len(dense) + 1)):
        part = images.images(start, stop)
        assert part.count == min(stop, len(dense)) - min(start, len(dense))
        np.testing.assert_array_equal(part.dense(), dense[start:stop])


def test_scores_by_slice_equal_scores_of_the_whole(images):
    torch.manual_seed(0)
    scorer = LeNetScorer(LeNet().eval(), "float32")
    whole = scorer.sparse_margins(images, 16)
    sliced = torch.cat(
        [scorer.sparse_margins(images.images(s, s + 16), 16) for s in range(0, images.count, 16)]
    )
    assert torch.equal(whole, sliced)
