"""A renderer first, torch's lazy triton import after: the order that segfaulted with CUDA torch."""

from __future__ import annotations

import os
import subprocess
import sys

SCRIPT = """
import mujoco, torch
from benchmark.sim.rendering import make_renderer
model = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size="1"/></worldbody></mujoco>')
renderer = make_renderer(model, 64, 64)
renderer.update_scene(mujoco.MjData(model))
renderer.render()
torch.optim.AdamW(torch.nn.Linear(2, 2).parameters())  # imports torch._dynamo (and triton)
print("ok")
"""


def test_training_after_rendering_does_not_crash_the_process() -> None:
    # In a subprocess: a segfault must fail this test, not kill the test run.
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    done = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True)
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr[-2000:]
