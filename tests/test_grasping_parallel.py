"""What makes the detector parallel and fast must not change its output: grouped box screening,
searching the samples in chunks, and the worker processes."""

import dataclasses
import os

import numpy as np
import pytest
import torch

from grasping.candidates import CandidateSettings, candidates_at, draw_samples
from grasping.classifier import LeNet
from grasping.detector import DetectorConfig, concat, detect, subset
from grasping.hand import HandGeometry
from grasping.neighbours import box_pairs
from grasping.preprocess import preprocess
from grasping.synthetic import DEFAULT_CAMERA_POS, partial_box_cloud
from grasping.workers import run_tasks

CAMERA = DEFAULT_CAMERA_POS
HAND = HandGeometry.robotiq_2f85()
LO, HI = np.array([0.0, -0.05, -0.01]), np.array([0.06, 0.05, 0.01])


@pytest.fixture(scope="module")
def cloud():
    return preprocess(partial_box_cloud(camera_pos_world=CAMERA), CAMERA)


def _brute_force(points, origins, frames, lo, hi):
    coords = np.einsum("qnj,qjk->qnk", points[None] - origins[:, None], frames)
    q, i = np.nonzero(np.all((coords >= lo) & (coords <= hi), axis=2))
    return q, i, coords[q, i]


def _random_frames(rng, n):
    return np.linalg.qr(rng.standard_normal((n, 3, 3)))[0]


@pytest.mark.parametrize("shared_thin_axis", [False, True])
def test_box_pairs_equals_a_brute_force_test(cloud, shared_thin_axis):
    rng = np.random.default_rng(0)
    points = cloud.points_world
    origins = points[rng.choice(len(points), 40)] + rng.normal(0, 0.01, (40, 3))
    frames = _random_frames(rng, 40)
    if shared_thin_axis:  # like GPD's hands: 8 rotations about each sample's axis
        axes = _random_frames(rng, 5)
        for q in range(40):
            axis = axes[q % 5][:, 2]
            a = np.cross(axis, rng.standard_normal(3))
            a /= np.linalg.norm(a)
            frames[q] = np.stack([a, np.cross(axis, a), axis], axis=1)
    got = box_pairs(points, origins, frames, LO, HI)
    want = _brute_force(points, origins, frames, LO, HI)
    assert len(want[0]) > 1000
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])
    np.testing.assert_allclose(got[2], want[2], atol=1e-12)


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
