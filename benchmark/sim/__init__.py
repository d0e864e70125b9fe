"""The simulated world: the MJCF scene (Gen3 + 2F-85, table, one built YCB object), the object's
settled pose, the wrist depth camera, the offscreen renderer, the object's true surface, the
objects' lookup and build, and the seeds of every random stream.

May import mujoco, `assets`, `benchmark.perception` and `benchmark.results`.
"""
