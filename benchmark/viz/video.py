"""A video of one trial: the scene from a fixed camera at ~30 frames per simulated second, the wrist
depth image the method saw inset, the top-5 grasps drawn at detection time, the phase and the
outcome as a caption.

Recording never changes the physics: every frame is rendered from a copy of the trial's MjData
(mujoco.Renderer.update_scene takes a non-const mjData), and the recorder only reads the state it
is handed (benchmark.execution.executor.Recorder). MP4 goes through imageio-ffmpeg (its ffmpeg
comes from PyPI), GIF and WebP through Pillow.
"""

from __future__ import annotations

import contextlib
import copy
import importlib.util
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from assets.errors import UserError
from benchmark.results.trials import TrialRow
from benchmark.sim.rendering import make_renderer
from benchmark.viz.grasp_figure import hand_segments
from grasping.grasp import Grasp
from grasping.hand import HandGeometry

VIDEO_SUFFIXES = (".mp4", ".gif", ".webp")
_HAND = HandGeometry.robotiq_2f85()
# Caption of what the arm does after each phase end that execution.Recorder.snap reports.
_NEXT_PHASE = {
    "start": "to pre-grasp",
    "pre-grasp": "approach",
    "grasp": "close",
    "closed": "lift",
    "lifted": "hold",
    "held": "held",
}
_CAPTION_PX = 26
# Rank 0 (best) green to rank 4 red, as in the other grasp figures.
_RANK_RGBA = np.array(
    [
        [0.1, 0.8, 0.2, 1],
        [0.55, 0.85, 0.1, 1],
        [0.95, 0.85, 0.1, 1],
        [1, 0.5, 0.1, 1],
        [0.9, 0.1, 0.1, 1],
    ],
    dtype=np.float32,
)


class VideoError(UserError, ValueError):
    """A video that cannot be written as asked (format, size)."""


@dataclass(frozen=True)
class VideoConfig:
    """Frame size (px), frames per simulated second, how long the stills last (s of video), the
    wrist inset's width as a fraction of the frame, the encoder quality (ffmpeg CRF for MP4,
    Pillow quality for WebP), the render meshes' simplification and anti-aliasing."""

    width: int = 640
    height: int = 480
    fps: float = 30.0
    still_s: float = 1.5
    inset_fraction: float = 0.3
    mp4_crf: int = 30
    webp_quality: int = 50
    # Grid (m) of the arm's simplified render meshes (lighter_meshes); 0 = the full meshes.
    mesh_cell_m: float = 0.004
    # Anti-aliasing samples of the render buffer (the model's default is 4).
    multisamples: int = 0

    def __post_init__(self) -> None:
        if self.width < 64 or self.height < 64 or self.width % 2 or self.height % 2:
            raise VideoError(f"video size {self.width}x{self.height}: give even sizes >= 64 px")
        if not 1 <= self.fps <= 120:
            raise VideoError(f"--fps {self.fps:g}: give 1 to 120 frames per simulated second")


def check_video_path(path: Path) -> Path:
    """path, or VideoError when its suffix is not a video format this module writes or its
    encoder is not installed (checked before any simulation)."""
    suffix = Path(path).suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise VideoError(f"{path}: give a video file ending in {', '.join(VIDEO_SUFFIXES)}")
    if suffix == ".mp4" and importlib.util.find_spec("imageio_ffmpeg") is None:
        raise VideoError(
            "MP4 videos need imageio-ffmpeg: pip install 'sim3dsgrasp[video]' (or write .gif/.webp)"
        )
    return Path(path)


class _Mp4Writer:
    """Frames streamed into ffmpeg (H.264, yuv420p: plays in browsers)."""

    def __init__(self, path: Path, config: VideoConfig) -> None:
        self._path, self._config = path, config
        self._gen: Any = None  # ffmpeg starts with the first frame: no frame, no file

    def _start(self) -> None:
        import imageio_ffmpeg

        config = self._config
        self._gen = imageio_ffmpeg.write_frames(
            str(self._path),
            (config.width, config.height),
            fps=config.fps,
            codec="libx264",
            pix_fmt_out="yuv420p",
            quality=None,
            output_params=["-crf", str(config.mp4_crf), "-preset", "veryfast"],
            macro_block_size=2,
        )
        self._gen.send(None)

    def add(self, frame: np.ndarray) -> None:
        if self._gen is None:
            self._start()
        self._gen.send(np.ascontiguousarray(frame))

    def close(self) -> None:
        if self._gen is not None:
            self._gen.close()
            self._gen = None


class _PillowWriter:
    """GIF / WebP: Pillow needs every frame at the end, kept palettised (1 byte a pixel)."""

    def __init__(self, path: Path, config: VideoConfig) -> None:
        self._path, self._config = path, config
        self._frames: list[Image.Image] = []
        self._gif = path.suffix.lower() == ".gif"
        self._palette: Image.Image | None = None

    def add(self, frame: np.ndarray) -> None:
        image = Image.fromarray(frame)
        if self._gif:
            # One palette (the first frame's) for all frames, so Pillow stores only the pixels
            # that changed; no dithering: flat colours compress far better in GIF's LZW.
            if self._palette is None:
                self._palette = image.quantize(colors=128, dither=Image.Dither.NONE)
            image = image.quantize(palette=self._palette, dither=Image.Dither.NONE)
        self._frames.append(image)

    def close(self) -> None:
        if not self._frames:
            return
        first, rest = self._frames[0], self._frames[1:]
        duration = round(1000 / self._config.fps)
        if self._gif:
            first.save(self._path, save_all=True, append_images=rest, duration=duration, loop=0)
        else:
            first.save(
                self._path,
                save_all=True,
                append_images=rest,
                duration=duration,
                loop=0,
                quality=self._config.webp_quality,
                method=2,
            )


def _writer(path: Path, config: VideoConfig) -> _Mp4Writer | _PillowWriter:
    return (
        _Mp4Writer(path, config) if path.suffix.lower() == ".mp4" else _PillowWriter(path, config)
    )


def lighter_meshes(
    model: mujoco.MjModel, cell_m: float, keep_body_ids: Sequence[int] = ()
) -> mujoco.MjModel:
    """A copy of `model` for rendering only, whose visual (group 2) meshes are simplified by
    vertex clustering on a `cell_m` grid (the faces of each cell's first vertex kept, in the
    mesh's own vertex array): the Menagerie arm's 136k triangles make Mesa's software renderer
    geometry-bound (~65 ms a frame); at 4 mm it draws ~45k (~30 ms) and looks the same at
    640x480. Meshes of geoms on keep_body_ids (the object) are left whole. The physics model is
    never touched."""
    out = copy.deepcopy(model)
    keep = set(keep_body_ids)
    meshes = {
        int(out.geom_dataid[g])
        for g in range(out.ngeom)
        if out.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH
        and out.geom_group[g] == 2
        and int(out.geom_bodyid[g]) not in keep
    }
    for i in sorted(meshes):
        va, nv = out.mesh_vertadr[i], out.mesh_vertnum[i]
        fa, nf = out.mesh_faceadr[i], out.mesh_facenum[i]
        faces = out.mesh_face[fa : fa + nf].copy()
        cells = np.floor(out.mesh_vert[va : va + nv] / cell_m).astype(np.int64)
        _, first, inverse = np.unique(cells, axis=0, return_index=True, return_inverse=True)
        merged = first[inverse.ravel()][faces]
        merged = merged[
            (merged[:, 0] != merged[:, 1])
            & (merged[:, 1] != merged[:, 2])
            & (merged[:, 0] != merged[:, 2])
        ]
        _, unique = np.unique(np.sort(merged, axis=1), axis=0, return_index=True)
        merged = merged[np.sort(unique)]
        # Each kept corner takes a normal (and texture coordinate) its vertex had.
        for per_corner in ("mesh_facenormal", "mesh_facetexcoord"):
            corners = getattr(out, per_corner)
            if per_corner == "mesh_facetexcoord" and out.mesh_texcoordnum[i] == 0:
                continue
            of_vertex = np.zeros(nv, np.int64)
            of_vertex[faces.ravel()] = corners[fa : fa + nf].ravel()
            corners[fa : fa + len(merged)] = of_vertex[merged]
        out.mesh_face[fa : fa + len(merged)] = merged
        out.mesh_facenum[i] = len(merged)
    return out


def _turbo_lut() -> np.ndarray:
    import matplotlib

    return (matplotlib.colormaps["turbo"](np.linspace(0, 1, 256))[:, :3] * 255).astype(np.uint8)


class TrialFilm:
    """The renderers of one scene (compiled once), reused for every trial filmed in it.

    model: the trial's MjModel; depth_camera_id: the wrist camera; object_body_id: the body whose
    meshes are drawn whole (lighter_meshes); near_far_m: the depth range the inset's colours span.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        depth_camera_id: int,
        config: VideoConfig | None = None,
        object_body_id: int | None = None,
        near_far_m: tuple[float, float] = (0.15, 0.9),
    ) -> None:
        self.model, self.config = model, config or VideoConfig()
        cfg = self.config
        keep = () if object_body_id is None else (object_body_id,)
        render_model = (
            lighter_meshes(model, cfg.mesh_cell_m, keep)
            if cfg.mesh_cell_m
            else copy.deepcopy(model)
        )
        # Multisampling is most of a frame's cost on the software renderer (4x: ~47 -> ~17 ms).
        render_model.vis.quality.offsamples = cfg.multisamples
        self._scene = make_renderer(render_model, cfg.height, cfg.width)
        # Shadows and reflections cost ~5x per frame on Mesa's software renderer.
        for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION):
            self._scene.scene.flags[flag] = False
        cam_w, cam_h = (int(v) for v in model.cam_resolution[depth_camera_id])
        self._inset_w = 2 * round(cfg.inset_fraction * cfg.width / 2)
        self._inset_h = 2 * round(self._inset_w * cam_h / cam_w / 2)
        self._copy = mujoco.MjData(model)
        self._near, self._far = near_far_m
        self._lut = _turbo_lut()
        self._font = ImageFont.load_default(size=max(10, cfg.height // 30))
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE

    def close(self) -> None:
        self._scene.close()

    @contextlib.contextmanager
    def recording(self, path: Path, lookat_m: np.ndarray, title: str) -> Iterator[TrialVideo]:
        """A TrialVideo into path (.mp4/.gif/.webp) looking at lookat_m (world, m); the file is
        written when the block ends, and removed when it ends with an exception."""
        path = check_video_path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        self.camera.lookat[:] = lookat_m
        self.camera.distance, self.camera.azimuth, self.camera.elevation = 1.0, 150.0, -25.0
        video = TrialVideo(self, _writer(path, self.config), title)
        try:
            yield video
        except BaseException:
            video.writer.close()
            path.unlink(missing_ok=True)
            raise
        video.writer.close()

    # --- frames ---------------------------------------------------------------------------------

    def _depth_rgb(self, depth_m: np.ndarray) -> np.ndarray:
        level = (depth_m - self._near) / (self._far - self._near)
        rgb = self._lut[np.clip(level * 255, 0, 255).astype(np.uint8)]
        rgb[(depth_m <= 0) | (depth_m >= self._far)] = 0
        return rgb

    def _inset_from(self, depth_m: np.ndarray) -> np.ndarray:
        """An observation's depth image (any size) shrunk to the inset (nearest pixel)."""
        rows = np.linspace(0, depth_m.shape[0] - 1, self._inset_h).astype(int)
        cols = np.linspace(0, depth_m.shape[1] - 1, self._inset_w).astype(int)
        return self._depth_rgb(depth_m[np.ix_(rows, cols)])

    def frame(
        self,
        data: mujoco.MjData,
        caption: str,
        inset_depth_m: np.ndarray,
        grasps: Sequence[Grasp] = (),
    ) -> np.ndarray:
        """One composed frame (H, W, 3) uint8 of `data` (only read: rendered from a copy), with
        the depth image inset_depth_m in the top right corner."""
        mujoco.mj_copyData(self._copy, self.model, data)
        self._scene.update_scene(self._copy, camera=self.camera)
        _add_grasps(self._scene.scene, grasps)
        image = self._scene.render().copy()
        inset = self._inset_from(inset_depth_m)
        h, w = inset.shape[:2]
        image[4 : 4 + h + 4, -w - 8 : -4] = 255  # a white frame round the inset
        image[6 : 6 + h, -w - 6 : -6] = inset
        return self._caption(image, caption)

    def _caption(self, image: np.ndarray, text: str) -> np.ndarray:
        band = max(_CAPTION_PX, self.config.height // 16)
        image[-band:] = (image[-band:] * 0.35).astype(np.uint8)
        pil = Image.fromarray(image)
        ImageDraw.Draw(pil).text(
            (8, self.config.height - band + 4), text, fill=(255, 255, 255), font=self._font
        )
        return np.asarray(pil)


def _add_grasps(scene: mujoco.MjvScene, grasps: Sequence[Grasp]) -> None:
    """The 2F-85 sketch (benchmark.viz.grasp_figure.hand_segments) of each grasp as capsules in the
    rendered scene, best (rank 0) green to red; drawn worst first so the best is on top."""
    for rank in reversed(range(min(len(grasps), len(_RANK_RGBA)))):
        segments = hand_segments(grasps[rank], _HAND, opening_m=grasps[rank].width_m)
        for start, end in segments:
            if scene.ngeom >= scene.maxgeom:
                return
            geom = scene.geoms[scene.ngeom]
            mujoco.mjv_initGeom(
                geom,
                mujoco.mjtGeom.mjGEOM_CAPSULE,
                np.zeros(3),
                np.zeros(3),
                np.zeros(9),
                _RANK_RGBA[rank],
            )
            mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, 0.003, start, end)
            scene.ngeom += 1


class TrialVideo:
    """The execution.Recorder of one trial's video (TrialFilm.recording makes it)."""

    def __init__(self, film: TrialFilm, writer: _Mp4Writer | _PillowWriter, title: str) -> None:
        self.film, self.writer, self.title = film, writer, title
        self.phase = "observe"
        self.n_frames = 0
        self._next_t = 0.0
        self._depth_m = np.zeros((2, 2))

    def _add(self, frame: np.ndarray, copies: int = 1) -> None:
        for _ in range(copies):
            self.writer.add(frame)
        self.n_frames += copies

    def _stills(self) -> int:
        return max(1, round(self.film.config.still_s * self.film.config.fps))

    def detected(self, data: mujoco.MjData, grasps: Sequence[Grasp], depth_m: np.ndarray) -> None:
        """The stills before execution: the settled scene, then the same with the top grasps
        drawn. depth_m: the wrist depth image the method saw (after the D430 model), the inset of
        every frame (a live wrist render would double the cost of a frame)."""
        film, self._depth_m = self.film, depth_m
        self._add(film.frame(data, f"{self.title} | observe", depth_m), self._stills())
        caption = f"{self.title} | detect: top {len(grasps)} (green = best)"
        self._add(film.frame(data, caption, depth_m, grasps), self._stills())
        self._next_t = float(data.time)

    def snap(self, data: mujoco.MjData, label: str) -> None:
        self.phase = _NEXT_PHASE.get(label, label)

    def tick(self, data: mujoco.MjData) -> None:
        if data.time + 1e-9 < self._next_t:
            return
        self._next_t += 1.0 / self.film.config.fps
        caption = f"{self.title} | {self.phase}  t = {data.time:.2f} s"
        self._add(self.film.frame(data, caption, self._depth_m))

    def finish(self, data: mujoco.MjData, row: TrialRow) -> None:
        """The last frame with the trial's outcome (its row of trials.csv)."""
        if row.success:
            outcome = f"SUCCESS, lifted {float(row.lift_height_m or 0.0):.2f} m"
        else:
            outcome = f"FAILED: {row.reason}"
        rank = row.executed_rank
        executed = f"executed rank {rank}" if rank is not None else "nothing executed"
        caption = f"{self.title} | {outcome} ({executed})"
        self._add(self.film.frame(data, caption, self._depth_m), self._stills())
