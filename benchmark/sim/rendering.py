"""The one way the project makes a `mujoco.Renderer`.

Under MUJOCO_GL=egl with Mesa's software renderer (llvmpipe), loading triton AFTER the first GL
context segfaults the process (two LLVMs in one process; triton comes with the CUDA builds of
torch and is imported lazily, e.g. by the AdamW constructor through torch._dynamo). Loading it
BEFORE the context is safe, so the renderer loads it first wherever it is installed.
"""

from __future__ import annotations

import functools
import importlib
import importlib.util

import mujoco


@functools.cache
def _load_triton_first() -> None:
    if importlib.util.find_spec("triton") is not None:
        importlib.import_module("triton")


def make_renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    """mujoco.Renderer(model, height, width), after triton (if installed) is loaded."""
    _load_triton_first()
    return mujoco.Renderer(model, height=height, width=width)
