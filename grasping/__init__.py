"""GPD-like grasp detection for a parallel-jaw gripper (Robotiq 2F-85), numpy/numba/torch only.

Entry point: grasping.detector.detect(points_world, camera_pos_world, DetectorConfig(...)).
This package never imports mujoco: it runs on real sensor clouds as well as simulated ones. The
point-by-point loops (hand search, box queries, grasp images) are numba kernels, compiled on the
first call (~20 s once per machine) and loaded from numba's cache afterwards (grasping/__pycache__,
or the user's cache folder where the package folder is read-only).
"""
