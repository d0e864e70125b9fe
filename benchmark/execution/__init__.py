"""Executing a grasp in the simulator: mink IK to the pre-grasp and grasp poses, approach,
close, lift and hold, scored on the object (GraspExecutor -> ExecutionResult), and the scripted
grasps of the physics sanity suite (`bench grasp`).

May import mink, mujoco, `grasping` (the Grasp type), `benchmark.sim` and `benchmark.results`.
"""
