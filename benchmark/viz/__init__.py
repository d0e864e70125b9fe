"""Pictures of what happened: the perception and grasp figures, `bench show` (a run folder's
saved trial, no simulator needed), `bench scene` captures, and the trial videos of
`bench run --videos` / `bench replay`.

May import matplotlib, Pillow, mujoco (the video renderer), `grasping`, `benchmark.sim` and
`benchmark.results`; `viz.show` imports no simulator.
"""
