"""Batched GPD grasp images: shape, range, determinism, batch independence, occlusion, values
against a per-candidate reference, the sparse form."""

import numpy as np
import pytest
import torch

from grasping.candidates import CandidateSettings, HandCandidates, generate_candidates
from grasping.hand import HandGeometry
from grasping.images import ImageGeometry, OcclusionMap, grasp_images, sparse_grasp_images
from grasping.preprocess import Cloud, preprocess
from grasping.synthetic import partial_box_cloud

CAMERA = np.array([0.45, 0.25, 0.45])


@pytest.fixture(scope="module")
def setup():
    cloud = preprocess(partial_box_cloud(camera_pos_world=CAMERA), CAMERA)
    cands, _ = generate_candidates(
        cloud,
        HandGeometry.robotiq_2f85(),
        CandidateSettings(num_samples=20),
        np.random.default_rng(0),
    )
    return cloud, cands, OcclusionMap(cloud.points_world, CAMERA, 0.003)


def _subset(c: HandCandidates, n: int) -> HandCandidates:
    return HandCandidates(c.base_world[:n], c.frames_world[:n], c.width_m[:n], c.sample_index[:n])


@pytest.mark.parametrize("channels", [15, 3])
def test_shape_range_and_content(setup, channels):
    cloud, cands, occ = setup
    img = grasp_images(cloud, cands, occ, channels, rng=np.random.default_rng(0))
    assert img.shape == (len(cands), channels, 60, 60)
    assert img.dtype == np.float32
    assert img.min() >= 0 and img.max() <= 1
    # every hand holds points between its fingers, so every image shows something
    assert np.all(img.reshape(len(cands), -1).max(axis=1) > 0)


def test_deterministic_and_batch_independent(setup):
    cloud, cands, occ = setup
    a = grasp_images(cloud, cands, occ, 15, rng=np.random.default_rng(5))
    b = grasp_images(cloud, cands, occ, 15, rng=np.random.default_rng(5))
    np.testing.assert_array_equal(a, b)
    part = grasp_images(cloud, _subset(cands, 3), occ, 15, rng=np.random.default_rng(5))
    np.testing.assert_array_equal(part, a[:3])


def test_single_point_lands_in_the_expected_pixels():
    # One point 3 cm along the approach and 2.5 cm along the binormal from the hand base.
    frame = np.eye(3)
    cand = HandCandidates(np.zeros((1, 3)), frame[None], np.zeros(1), np.zeros(1, np.int64))
    cloud = Cloud(np.array([[0.03, 0.025, 0.0]]), np.array([[0.0, 1.0, 0.0]]))
    img = grasp_images(cloud, cand, None, 3)
    geo = ImageGeometry()
    row, col = int(0.03 / geo.depth_m * 60), int((0.025 + 0.05) / geo.width_m * 60)
    assert np.flatnonzero(img[0, 0]).tolist() == [row * 60 + col]
    np.testing.assert_allclose(img[0, :, row, col], [0.5, 1.0, 0.5])


def test_occlusion_map():
    cloud = preprocess(partial_box_cloud(camera_pos_world=CAMERA), CAMERA)
    occ = OcclusionMap(cloud.points_world, CAMERA, 0.003)
    inside_box = np.array([[0.0, 0.0, 0.075]])
    between_camera_and_box = (np.array([0.025, 0.06, 0.15]) + CAMERA) / 2
    assert occ.occluded(inside_box)[0]
    assert not occ.occluded(between_camera_and_box[None])[0]
    assert not occ.occluded(cloud.points_world).any()  # observed points are not hidden
    # The batched hand-frame query agrees with the world-frame one.
    rng = np.random.default_rng(2)
    rot, _ = np.linalg.qr(rng.normal(size=(4, 3, 3)))
    rot[np.linalg.det(rot) < 0, :, 2] *= -1
    bases = rng.normal(scale=0.05, size=(4, 3)) + [0, 0, 0.075]
    probes = rng.normal(scale=0.03, size=(50, 3))
    world = bases[:, None, :] + np.einsum("cjk,pk->cpj", rot, probes)
    batched = occ.occluded_in_hands(bases, rot, probes)
    np.testing.assert_array_equal(batched, occ.occluded(world.reshape(-1, 3)).reshape(4, 50))
    assert batched.any() and not batched.all()


def test_15_channels_need_an_rng(setup):
    cloud, cands, occ = setup
    with pytest.raises(ValueError, match="rng"):
        grasp_images(cloud, cands, occ, 15)


def _reference_images(cloud, cands, occ, geo, rng) -> np.ndarray:
    """GPD's 15-channel images (C, 15, size, size), one candidate and one pixel at a time."""
    size, lo, hi = geo.size, geo.lo, geo.lo + geo.extent
    probes = lo + rng.random((geo.occlusion_probes, 3)) * geo.extent
    out = np.zeros((len(cands), 15, size, size), dtype=np.float32)
    for c in range(len(cands)):
        frame = np.broadcast_to(cands.frames_world[c], (len(cloud), 3, 3))
        uvw = np.einsum("mj,mjk->mk", cloud.points_world - cands.base_world[c], frame)
        inside = np.all((uvw >= lo) & (uvw <= hi), axis=1)
        unit = np.clip((uvw[inside] - lo) / geo.extent, 0, 1)
        cell = np.minimum((unit * size).astype(int), size - 1)
        normals = np.einsum("mj,mjk->mk", cloud.normals_world[inside], frame[: inside.sum()])
        hidden = occ.occluded_in_hands(
            cands.base_world[c : c + 1], cands.frames_world[c : c + 1], probes
        )[0]
        probe_cell = np.minimum(((probes - lo) / geo.extent * size).astype(int), size - 1)
        for p, (r, k, d) in enumerate(((0, 1, 2), (2, 1, 0), (0, 2, 1))):
            for row, col in set(zip(cell[:, r], cell[:, k], strict=True)):
                here = (cell[:, r] == row) & (cell[:, k] == col)
                out[c, 5 * p : 5 * p + 3, row, col] = (normals[here].mean(axis=0) + 1) / 2
                out[c, 5 * p + 3, row, col] = (1 - unit[here, d]).max()
            for row, col in set(zip(probe_cell[:, r], probe_cell[:, k], strict=True)):
                here = (probe_cell[:, r] == row) & (probe_cell[:, k] == col)
                out[c, 5 * p + 4, row, col] = hidden[here].mean()
    return out


def test_values_equal_a_per_candidate_reference_and_memory_is_pixel_major(setup):
    cloud, cands, occ = setup
    part = _subset(cands, 6)
    img = grasp_images(cloud, part, occ, 15, rng=np.random.default_rng(3))
    ref = _reference_images(cloud, part, occ, ImageGeometry(), np.random.default_rng(3))
    np.testing.assert_allclose(img, ref, rtol=1e-6, atol=1e-7)
    assert np.array_equal(img[:, 4::5] > 0, ref[:, 4::5] > 0)  # the same occluded pixels
    assert img.transpose(0, 2, 3, 1).flags.c_contiguous  # (C, 60, 60, 15) memory
    assert torch.from_numpy(img).is_contiguous(memory_format=torch.channels_last)


def test_sparse_images_list_each_nonzero_once(setup):
    cloud, cands, occ = setup
    sparse = sparse_grasp_images(cloud, cands, occ, 15, rng=np.random.default_rng(5))
    dense = sparse.dense()
    listed = np.zeros(dense.transpose(0, 2, 3, 1).shape, dtype=int).reshape(-1, 15)
    for part in sparse.parts:
        assert part.values.dtype == np.float32 and len(np.unique(part.pixel)) == len(part.pixel)
        listed[part.pixel, part.channel : part.channel + part.values.shape[1]] += 1
    assert listed.max() == 1
    unlisted = listed.reshape(dense.transpose(0, 2, 3, 1).shape).transpose(0, 3, 1, 2) == 0
    assert not dense[unlisted].any()


def _hands(bases: np.ndarray) -> HandCandidates:
    n = len(bases)
    return HandCandidates(bases, np.tile(np.eye(3), (n, 1, 1)), np.zeros(n), np.zeros(n, np.int64))


def test_no_candidates_and_empty_boxes(setup):
    cloud, _, occ = setup
    none = sparse_grasp_images(
        cloud, _hands(np.zeros((0, 3))), occ, 15, rng=np.random.default_rng(0)
    )
    assert none.count == 0 and none.dense().shape == (0, 15, 60, 60)
    assert all(len(p.pixel) == 0 and p.values.dtype == np.float32 for p in none.parts)
    # Two hands far from the cloud: no surface pixels, only the (unoccluded) probe pixels.
    far = grasp_images(cloud, _hands(np.full((2, 3), 5.0)), occ, 15, rng=np.random.default_rng(0))
    assert far.shape == (2, 15, 60, 60) and not far.any()
    assert not grasp_images(cloud, _hands(np.full((1, 3), 5.0)), None, 3).any()


def test_points_on_the_box_faces_are_inside_and_land_in_the_edge_pixels():
    geo = ImageGeometry()
    lo, hi = geo.lo, geo.lo + geo.extent
    corners = np.array([lo, hi, [hi[0], lo[1], 0.0], [0.03, hi[1], lo[2]]])
    beyond = corners[:2] + [[-1e-9, 0, 0], [0, 1e-9, 0]]  # just outside
    normals = np.tile([0.0, 0.0, 1.0], (6, 1))
    cloud = Cloud(np.concatenate([corners, beyond]), normals)
    img = grasp_images(cloud, _hands(np.zeros((1, 3))), None, 3, geo)[0]
    # projection 0: rows = approach, cols = binormal; the last cell takes the upper face
    want = {(0, 0), (59, 59), (59, 0), (30, 59)}
    assert set(zip(*np.nonzero(img[2]), strict=True)) == want
    np.testing.assert_array_equal(img[:, 0, 0], [0.5, 0.5, 1.0])


def test_a_pixel_averages_its_normals_in_point_order():
    # Three points in one pixel; their mean normal is summed in point order, then divided.
    normals = np.array([[0.1, 0.7, 0.0], [1e-17, -0.3, 0.0], [0.2, 0.1, 0.0]])
    cloud = Cloud(np.tile([0.03, 0.0, 0.0], (3, 1)), normals)
    img = grasp_images(cloud, _hands(np.zeros((1, 3))), None, 3)[0]
    row, col = 30, 30
    want = ((normals[0] + normals[1] + normals[2]) / 3 + 1) / 2
    np.testing.assert_array_equal(img[:, row, col], want.astype(np.float32))
