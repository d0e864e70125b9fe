"""Point-cloud operators: farthest point sampling, kNN, Chamfer distance, F-score.

All batched functions take float tensors of shape (B, N, 3) in one common frame (the units are
whatever the caller uses: metres for `points_world`, unitless after normalisation). No CUDA
extensions: torch, with FPS of CPU tensors in numpy (completion/farthest_point.py).
Nearest-neighbour searches use scipy's cKDTree on CPU tensors and chunked brute force (`chunk`
query rows at a time) elsewhere, so an 8192 x 8192 distance matrix never exists whole.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import torch
from scipy.spatial import cKDTree

from completion.farthest_point import farthest_point_indices

ChamferKind = Literal["l1", "l2"]
KnnMethod = Literal["auto", "kdtree", "brute"]

DEFAULT_CHUNK = 2048


def farthest_point_sample(
    points: torch.Tensor,
    n_samples: int,
    start_index: int | torch.Tensor | None = None,
    rng: np.random.Generator | None = None,
) -> torch.Tensor:
    """Indices (B, n_samples) of a farthest point sampling of `points` (B, N, 3).

    The first point is, in order of precedence: `start_index` (an int for all clouds or a (B,)
    tensor), a uniformly random index drawn from `rng`, or else the point farthest from the cloud's
    centroid. The default makes the selected SET independent of the input order (up to exact
    distance ties), which keeps the completion network permutation invariant. Each later point
    maximises the Euclidean distance to the already selected ones; ties resolve to the lowest index.
    Float32/float64 CPU tensors run `completion.farthest_point` (numpy, same indices as the torch
    loop, much faster); other devices and dtypes run the torch loop.
    """
    if points.dim() != 3 or points.shape[-1] != 3:
        raise ValueError(f"points must have shape (B, N, 3), got {tuple(points.shape)}")
    b, n, _ = points.shape
    if not 0 < n_samples <= n:
        raise ValueError(
            f"cannot sample {n_samples} points from a cloud of {n}: need 0 < n_samples <= N"
        )
    device = points.device
    if start_index is not None:
        first = torch.as_tensor(start_index, device=device, dtype=torch.long).expand(b).clone()
    elif rng is not None:
        first = torch.as_tensor(rng.integers(0, n, size=b), device=device, dtype=torch.long)
    else:
        centroid = points.mean(dim=1, keepdim=True)
        first = ((points - centroid) ** 2).sum(-1).argmax(dim=1)
    if device.type == "cpu" and points.dtype in (torch.float32, torch.float64):
        clouds = points.detach().numpy()
        starts = first.tolist()
        return torch.from_numpy(
            np.stack([farthest_point_indices(clouds[i], n_samples, starts[i]) for i in range(b)])
        )
    return farthest_point_loop(points, n_samples, first)


def farthest_point_loop(points: torch.Tensor, n_samples: int, first: torch.Tensor) -> torch.Tensor:
    """The FPS loop in torch (any device): indices (B, n_samples) from the start indices (B,)."""
    b, n, _ = points.shape
    device = points.device
    pts = points.detach().transpose(1, 2).contiguous()  # B, 3, N: contiguous rows per coordinate
    idx = torch.empty(b, n_samples, dtype=torch.long, device=device)
    nearest_sq = torch.full((b, n), float("inf"), dtype=pts.dtype, device=device)
    current = first
    for i in range(n_samples):
        idx[:, i] = current
        centre = torch.gather(pts, 2, current.view(b, 1, 1).expand(b, 3, 1))
        torch.minimum(nearest_sq, (pts - centre).square_().sum(1), out=nearest_sq)
        current = nearest_sq.argmax(dim=1)
    return idx


def gather_points(points: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """points (B, N, C) indexed by idx (B, ...) -> (B, ..., C); differentiable in `points`."""
    b = points.shape[0]
    flat = idx.reshape(b, -1)
    out = torch.gather(points, 1, flat.unsqueeze(-1).expand(-1, -1, points.shape[-1]))
    return out.reshape(*idx.shape, points.shape[-1])


def knn(
    query: torch.Tensor,
    ref: torch.Tensor,
    k: int,
    chunk: int = DEFAULT_CHUNK,
    method: KnnMethod = "auto",
) -> tuple[torch.Tensor, torch.Tensor]:
    """k nearest neighbours in `ref` (B, N, D) of every `query` row (B, M, D).

    Returns (squared distances (B, M, k), indices (B, M, k)), nearest first. Not differentiable
    (callers gather and recompute what needs gradients). method="brute": chunked torch.cdist +
    topk, `chunk` query rows at a time (any device); "kdtree": scipy's cKDTree per cloud (CPU; ~50x
    faster than brute force for 8192 x 8192 on 2 cores); "auto": kdtree for CPU tensors, brute
    otherwise.
    """
    if k > ref.shape[1]:
        raise ValueError(
            f"k={k} neighbours requested but the reference cloud has {ref.shape[1]} points"
        )
    if method == "auto":
        method = "kdtree" if query.device.type == "cpu" else "brute"
    with torch.no_grad():
        if method == "kdtree":
            return _knn_kdtree(query, ref, k)
        if method == "brute":
            return _knn_brute(query, ref, k, chunk)
    raise ValueError(f"method must be 'auto', 'kdtree' or 'brute', got {method!r}")


def _knn_brute(
    query: torch.Tensor, ref: torch.Tensor, k: int, chunk: int
) -> tuple[torch.Tensor, torch.Tensor]:
    dists, idxs = [], []
    for s in range(0, query.shape[1], chunk):
        d = torch.cdist(query[:, s : s + chunk], ref).pow(2)
        val, ind = d.topk(k, dim=-1, largest=False, sorted=True)
        dists.append(val)
        idxs.append(ind)
    return torch.cat(dists, 1), torch.cat(idxs, 1)


def _knn_kdtree(
    query: torch.Tensor, ref: torch.Tensor, k: int
) -> tuple[torch.Tensor, torch.Tensor]:
    q = query.detach().cpu().numpy()
    r = ref.detach().cpu().numpy()
    workers = torch.get_num_threads()
    dist = np.empty((q.shape[0], q.shape[1], k), dtype=np.float64)
    idx = np.empty((q.shape[0], q.shape[1], k), dtype=np.int64)
    for i in range(q.shape[0]):
        d, j = cKDTree(r[i]).query(q[i], k=k, workers=workers)
        dist[i] = d.reshape(q.shape[1], k)
        idx[i] = j.reshape(q.shape[1], k)
    return (
        torch.from_numpy(dist**2).to(query.dtype),
        torch.from_numpy(idx).to(query.device),
    )


def nearest_distance(
    a: torch.Tensor, b: torch.Tensor, chunk: int = DEFAULT_CHUNK, method: KnnMethod = "auto"
) -> torch.Tensor:
    """Euclidean distance (B, M) from each point of `a` (B, M, 3) to its nearest point in `b` (B,
    N, 3).

    The nearest-neighbour search runs chunked without autograd; the distance is then recomputed from
    the matched pairs, so gradients flow to both `a` and `b` at O(M) memory (the subgradient of
    min).
    """
    _, idx = knn(a, b, 1, chunk, method)
    matched = gather_points(b, idx[..., 0])
    return torch.linalg.vector_norm(a - matched, dim=-1)


def chamfer_distance(
    a: torch.Tensor,
    b: torch.Tensor,
    kind: ChamferKind = "l1",
    chunk: int = DEFAULT_CHUNK,
    method: KnnMethod = "auto",
) -> torch.Tensor:
    """Per-sample Chamfer distance (B,) between clouds a (B, M, 3) and b (B, N, 3), PoinTr
    conventions.

    With d_ab(i) = min_j |a_i - b_j| (Euclidean) and d_ba likewise:
      kind="l2": mean_i d_ab(i)^2 + mean_j d_ba(j)^2          (squared units; paper tables report
      x1000)
      kind="l1": (mean_i d_ab(i) + mean_j d_ba(j)) / 2        (same units as the points)
    """
    d_ab = nearest_distance(a, b, chunk, method)
    d_ba = nearest_distance(b, a, chunk, method)
    if kind == "l2":
        return (d_ab**2).mean(1) + (d_ba**2).mean(1)
    if kind == "l1":
        return (d_ab.mean(1) + d_ba.mean(1)) / 2
    raise ValueError(f"kind must be 'l1' or 'l2', got {kind!r}")


def fscore(
    pred: torch.Tensor,
    gt: torch.Tensor,
    threshold: float = 0.01,
    chunk: int = DEFAULT_CHUNK,
    method: KnnMethod = "auto",
) -> torch.Tensor:
    """Per-sample F-score (B,) at distance `threshold` (same units as the points).

    precision = fraction of `pred` points within `threshold` of `gt`; recall = the converse;
    F = 2PR / (P + R), and 0 when both are 0.
    """
    with torch.no_grad():
        precision = (nearest_distance(pred, gt, chunk, method) < threshold).float().mean(1)
        recall = (nearest_distance(gt, pred, chunk, method) < threshold).float().mean(1)
        denom = precision + recall
        return torch.where(denom > 0, 2 * precision * recall / denom.clamp_min(1e-12), 0.0)


def chamfer_distance_np(a: np.ndarray, b: np.ndarray, kind: ChamferKind = "l1") -> float:
    """Chamfer distance between two single clouds a (M, 3), b (N, 3) as numpy, float64."""
    ta = torch.as_tensor(np.asarray(a, dtype=np.float64)).unsqueeze(0)
    tb = torch.as_tensor(np.asarray(b, dtype=np.float64)).unsqueeze(0)
    return float(chamfer_distance(ta, tb, kind)[0])


def fscore_np(pred: np.ndarray, gt: np.ndarray, threshold: float = 0.01) -> float:
    """F-score between two single clouds pred (M, 3), gt (N, 3) as numpy, float64."""
    tp = torch.as_tensor(np.asarray(pred, dtype=np.float64)).unsqueeze(0)
    tg = torch.as_tensor(np.asarray(gt, dtype=np.float64)).unsqueeze(0)
    return float(fscore(tp, tg, threshold)[0])


def farthest_point_sample_np(
    points: np.ndarray, n_samples: int, rng: np.random.Generator | None = None
) -> np.ndarray:
    """Indices (n_samples,) of an FPS of one cloud points (N, 3); see `farthest_point_sample`."""
    t = torch.as_tensor(np.asarray(points, dtype=np.float64)).unsqueeze(0)
    return farthest_point_sample(t, n_samples, rng=rng)[0].numpy()
