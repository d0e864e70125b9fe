"""What makes the detector parallel must not change its output: searching the samples in chunks
and the worker processes (box_pairs' grouped screening: test_grasping_neighbours.py)."""

import dataclasses
import os

import numpy as np
import pytest
import torch

from grasping.candidates import CandidateSettings, candidates_at, draw_samples
from grasping.classifier import LeNet
from grasping.detector import DetectorConfig, concat, detect, subset
from grasping.hand import HandGeometry
from grasping.preprocess import preprocess
from grasping.synthetic import DEFAULT_CAMERA_POS, partial_box_cloud
from grasping.workers import run_tasks

CAMERA = DEFAULT_CAMERA_POS
HAND = HandGeometry.robotiq_2f85()


@pytest.fixture(scope="module")
def cloud():
    return preprocess(partial_box_cloud(camera_pos_world=CAMERA), CAMERA)


def test_searching_samples_in_chunks_gives_the_same_hands(cloud):
    settings = CandidateSettings(num_samples=120)
    samples = draw_samples(cloud, settings, np.random.default_rng(3))
    whole, counts = candidates_at(cloud, samples, HAND, settings)
    parts = [candidates_at(cloud, samples[k::3], HAND, settings) for k in range(3)]
    dealt = concat([p[0] for p in parts])
    merged = subset(dealt, np.argsort(dealt.sample_index, kind="stable"))
    assert len(whole) > 50
    for field in dataclasses.fields(whole):
        np.testing.assert_array_equal(getattr(merged, field.name), getattr(whole, field.name))
    assert sum(p[1].kept for p in parts) == counts.kept == len(whole)
    assert sum(p[1].hands_tested for p in parts) == counts.hands_tested


@pytest.mark.parametrize("scorer", ["cnn", "antipodal"])
def test_worker_processes_give_the_in_process_result(scorer, one_torch_thread):
    points = partial_box_cloud(camera_pos_world=CAMERA)
    cfg = DetectorConfig(num_samples=60, scorer=scorer)
    one = detect(points, CAMERA, cfg)
    two = detect(points, CAMERA, dataclasses.replace(cfg, workers=2))
    assert len(one.grasps) == cfg.num_selected
    assert [g.to_dict() for g in one.grasps] == [g.to_dict() for g in two.grasps]
    assert dataclasses.asdict(one.diagnostics) == dataclasses.asdict(two.diagnostics)


def test_worker_processes_use_the_callers_classifier_and_see_its_updates(one_torch_thread):
    points = partial_box_cloud(camera_pos_world=CAMERA)
    cfg = DetectorConfig(num_samples=40)
    torch.manual_seed(0)
    net = LeNet().eval()

    def scores(workers: int) -> list[float]:
        res = detect(points, CAMERA, dataclasses.replace(cfg, workers=workers), classifier=net)
        return [g.score for g in res.grasps]

    before = scores(2)
    assert before == scores(1)
    with torch.no_grad():
        net.head[3].bias.add_(torch.tensor([0.0, 1.0]))  # every margin + 1
    after = scores(2)
    assert after == scores(1)
    np.testing.assert_allclose(after, np.array(before) + 1.0, atol=1e-4)


def _die(job, classifier):
    os._exit(3)


def test_a_dead_worker_gives_a_clear_error():
    with pytest.raises(RuntimeError, match="worker process died"):
        run_tasks(_die, [None], 2, None)
