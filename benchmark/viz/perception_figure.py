"""Pictures for people: the perception result and an overview of the scene."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from benchmark.perception.observation import Observation  # noqa: E402
from benchmark.perception.pipeline import Perception  # noqa: E402
from benchmark.perception.segmentation import mask_from_indices  # noqa: E402
from benchmark.sim.rendering import make_renderer


def save_perception_figure(path: Path, observation: Observation, perception: Perception) -> None:
    """RGB (if rendered), depth, the segmented pixels, and the segmented cloud in 3-D (world)."""
    valid = observation.depth_m > 0
    depth = np.where(valid, observation.depth_m, np.nan)
    pred = mask_from_indices(perception.object_cloud.pixels(), depth.shape)
    has_rgb = observation.rgb is not None
    panels = 4 if has_rgb else 3
    fig = plt.figure(figsize=(4.6 * panels, 3.4), constrained_layout=True)
    images = [fig.add_subplot(1, panels, i + 1) for i in range(panels - 1)]
    ax = iter(images)
    if observation.rgb is not None:
        a = next(ax)
        a.imshow(observation.rgb)
        a.set_title("wrist camera (colour, for reference)", fontsize=9)
    a = next(ax)
    # Colour range from the near part of the view: the floor far behind the table would flatten it.
    lo, hi = np.percentile(observation.depth_m[valid], [1, 90]) if valid.any() else (0.0, 1.0)
    im = a.imshow(depth, cmap="turbo", vmin=lo, vmax=hi)
    fig.colorbar(im, ax=a, label="depth (m)", shrink=0.8)
    a.set_facecolor("black")
    a.set_title("D430 depth, 848x480 (black: no return)", fontsize=9)
    a = next(ax)
    a.imshow(depth, cmap="gray", vmin=lo, vmax=hi)
    overlay = np.zeros((*depth.shape, 4))
    overlay[pred] = (0.1, 0.9, 0.2, 0.8)
    overlay[observation.gt_object_mask & ~pred] = (1.0, 0.1, 0.1, 0.8)
    a.imshow(overlay)
    a.set_title(
        f"segmented: {len(perception.object_cloud)} points, IoU {perception.segmentation_iou:.3f}"
        "\n(green: segmented, red: missed object pixels)",
        fontsize=9,
    )
    for a in images:
        a.set_xticks([])
        a.set_yticks([])
    a3 = fig.add_subplot(1, panels, panels, projection="3d")
    points = perception.object_cloud.points_world
    if len(points):
        step = max(1, len(points) // 4000)
        p = points[::step]
        a3.scatter(p[:, 0], p[:, 1], p[:, 2], c=p[:, 2], cmap="viridis", s=1)
        centre, half = p.mean(axis=0), 0.5 * np.ptp(p, axis=0).max()
        a3.set(xlim=centre[0] + np.array([-half, half]), ylim=centre[1] + np.array([-half, half]))
        a3.set(zlim=centre[2] + np.array([-half, half]))
    a3.set_title("object cloud, world frame (m)", fontsize=9)
    a3.tick_params(labelsize=6)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def render_overview(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    lookat: tuple[float, float, float] = (0.35, 0.0, 0.2),
    distance: float = 1.6,
    azimuth: float = 215.0,
    elevation: float = -25.0,
    size: tuple[int, int] = (480, 640),
) -> np.ndarray:
    """RGB (H, W, 3) from a free camera looking at the robot and the table."""
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = lookat
    camera.distance = distance
    camera.azimuth = azimuth
    camera.elevation = elevation
    with make_renderer(model, size[0], size[1]) as renderer:
        renderer.update_scene(data, camera=camera)
        return renderer.render().copy()
