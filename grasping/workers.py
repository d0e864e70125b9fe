"""Worker processes for the detector (DetectorConfig.workers > 1).

The hand search and the grasp images are numpy code that holds Python's GIL for most of its time:
two threads run it no faster than one (measured: 1.03x), so the detector parallelises over
processes. A pool is started on first use and kept for the life of the process, one at a time:
starting one costs ~2 s (each worker imports torch and receives the classifier's weights once).
Each task is a module-level function applied to a picklable job and the worker's classifier.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import threading
import weakref
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

import torch

from grasping.classifier import LeNet

# In a worker process: the classifier its tasks use (None: the detector scores geometrically).
_WORKER_CLASSIFIER: LeNet | None = None


def _init_worker(torch_threads: int, weights: dict[str, Any] | None) -> None:
    global _WORKER_CLASSIFIER
    _keep_freed_memory()
    torch.set_num_threads(torch_threads)
    if weights is not None:
        net = LeNet(weights["in_channels"], weights["image_size"], tuple(weights["widths"]))
        net.load_state_dict(weights["state"])
        _WORKER_CLASSIFIER = net.eval()


def _keep_freed_memory() -> None:
    """Let glibc's malloc serve numpy's large temporaries (0.1-10 MB, thousands per detection)
    from memory it keeps, instead of mapping fresh pages for each one and returning them to the
    OS: page faults cost ~30% of the image creation time. Only in the worker processes, which
    this module owns; a no-op where the C library is not glibc."""
    try:
        libc = ctypes.CDLL("libc.so.6")
    except OSError:
        return
    m_trim_threshold, m_mmap_threshold = -1, -3
    libc.mallopt(m_mmap_threshold, 32 * 1024 * 1024)  # glibc's maximum on 64-bit systems
    libc.mallopt(m_trim_threshold, 1024 * 1024 * 1024)


def _call(task: Callable[[Any, LeNet | None], Any], job: Any) -> Any:
    return task(job, _WORKER_CLASSIFIER)


def _weights(net: LeNet | None) -> dict[str, Any] | None:
    if net is None:
        return None
    state = {k: v.detach().clone() for k, v in net.state_dict().items()}
    return {
        "in_channels": net.in_channels,
        "image_size": net.image_size,
        "widths": net.widths,
        "state": state,
    }


class _Pool:
    """A process pool bound to (workers, torch threads, one classifier and its weights' state)."""

    def __init__(self, workers: int, classifier: LeNet | None) -> None:
        self.workers = workers
        self.torch_threads = torch.get_num_threads()
        self.classifier = None if classifier is None else weakref.ref(classifier)
        self.versions = _versions(classifier)
        self.executor = ProcessPoolExecutor(
            workers,
            # spawn, not fork: a forked child of a process with torch / OpenMP state may hang.
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_init_worker,
            initargs=(self.torch_threads, _weights(classifier)),
        )

    def serves(self, workers: int, classifier: LeNet | None) -> bool:
        same_net = (self.classifier is None and classifier is None) or (
            self.classifier is not None and self.classifier() is classifier
        )
        return (
            same_net
            and self.workers == workers
            and self.torch_threads == torch.get_num_threads()
            and self.versions == _versions(classifier)
        )


def _versions(net: LeNet | None) -> tuple[int, ...]:
    return () if net is None else tuple(p._version for p in net.parameters())


_POOL: _Pool | None = None
_POOL_LOCK = threading.Lock()


def _pool(workers: int, classifier: LeNet | None) -> _Pool:
    global _POOL
    with _POOL_LOCK:
        if _POOL is None or not _POOL.serves(workers, classifier):
            if _POOL is not None:
                _POOL.executor.shutdown(wait=False, cancel_futures=True)
            _POOL = _Pool(workers, classifier)
        return _POOL


def run_tasks(
    task: Callable[[Any, LeNet | None], Any],
    jobs: list[Any],
    workers: int,
    classifier: LeNet | None,
) -> list[Any]:
    """[task(job, classifier) for job in jobs], run on a pool of `workers` processes (each with
    its own copy of classifier and the caller's torch thread count), in order."""
    pool = _pool(workers, classifier)
    futures: list[Future] = [pool.executor.submit(_call, task, job) for job in jobs]
    try:
        return [f.result() for f in futures]
    except BrokenProcessPool as exc:
        shutdown()
        raise RuntimeError(
            "a detector worker process died: see its traceback above. A script that detects with "
            'workers > 1 must keep its top-level code under `if __name__ == "__main__":` (the '
            "workers are spawned and import the main module); otherwise it was killed (memory?). "
            "The pool is closed and the next call starts a new one; DetectorConfig(workers=1) "
            "detects in-process"
        ) from exc


def shutdown() -> None:
    """Stop the worker processes (a later detect() with workers > 1 starts new ones)."""
    global _POOL
    with _POOL_LOCK:
        if _POOL is not None:
            _POOL.executor.shutdown(wait=True, cancel_futures=True)
            _POOL = None
