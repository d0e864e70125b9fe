"""Training data made in the simulator and the jobs that learn from it: the completion network's
partial/complete pairs (`bench completion generate`) and the grasp classifier's labelled images
(`bench classifier generate|train|eval`).

May import everything below `benchmark.run`: `benchmark.methods`, `benchmark.sim`,
`benchmark.report`, `completion`, `grasping`.
"""
