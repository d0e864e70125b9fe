"""Every partial cloud of a benchmark loop: each object of a selector, each pose of a seed, settled,
observed and segmented as a trial sees it (World.snapshot), one View at a time.

The scripts that time or check a stage on the benchmark's own clouds all start from this loop.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np

from assets.ycb.build import build_object
from assets.ycb.catalog import ObjectSpec
from benchmark.sim.objects import resolve_objects
from benchmark.sim.world import Snapshot, World, WorldConfig


@dataclass(frozen=True, eq=False)
class View:
    """One object at one pose of one seed: its snapshot and the world it was taken in.

    `world` stays open only while the iterator is on this object (it is closed before the next
    object's world is built): use it then, e.g. to render the settled state again.
    """

    spec: ObjectSpec
    pose_index: int
    seed: int
    snapshot: Snapshot
    world: World

    @property
    def points_world(self) -> np.ndarray:
        """The segmented object cloud (N, 3), world frame (m), as float64."""
        return np.asarray(self.snapshot.perception.object_cloud.points_world, dtype=np.float64)

    @property
    def camera_pos_world(self) -> np.ndarray:
        """The camera position (3,) that saw the cloud, world frame (m), as float64."""
        return np.asarray(self.snapshot.perception.object_cloud.camera_pos_world, dtype=np.float64)


def benchmark_views(
    objects: str, poses: Iterable[int], seed: int, config: WorldConfig | None = None
) -> Iterator[View]:
    """A View per object of `objects` (a catalogue selector, e.g. "all"; missing YCB meshes are
    fetched) and pose of `poses`, objects in the selector's order, poses in the given order,
    each object built with `config.build` and simulated in one World of `config` (default
    WorldConfig()) that is closed when the iterator leaves it."""
    config = config or WorldConfig()
    poses = tuple(poses)
    for spec in resolve_objects(objects):
        with World(build_object(spec, None, config.build), config) as world:
            for pose in poses:
                yield View(spec, pose, seed, world.snapshot(pose, seed), world)
