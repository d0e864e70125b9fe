"""The detector's hand searches, by name: the grasping.detector.DetectorConfig fields each one
sets on top of the benchmark's detector (benchmark.methods.registry.detector_config). Cheap to
import (the CLI's choices)."""

from typing import Any

# Issue #26; the variants tried: scripts/experiments/hand_search_variants.py,
# results/hand_search_variants/.
HAND_SEARCHES: dict[str, dict[str, Any]] = {
    # GPD's search: a finger may touch the cloud, the table drops hands after they are deepened,
    # hands turn about the curvature axis; the first LeNet. The tables' detector before #26.
    "gpd": {},
    # The default: the hand search chosen off the tables (results/hand_search_variants/):
    # fingers and palm 3 mm clear of the cloud (the hulls' p99 departure from the mesh), the
    # table an obstacle of the search, hands about all three axes of GPD's frame at 4 angles each
    # (as good as 8 on the tuning objects at 0.6x the detection time), and the LeNet trained on
    # such candidates; hands at 125 samples of the cloud, not 500 (GPD's ROS configuration): on
    # the tuning objects as good, at a third of the detection time (issue #27;
    # scripts/experiments/speed_variants.py, results/speed_variants*/).
    "clear-all-axes": {
        "num_samples": 125,
        "finger_clearance_m": 0.003,
        "table_in_search": True,
        "hand_axes": (0, 1, 2),
        "num_orientations": 4,
        "classifier_weights": "lenet15_small_ycb_sim_clear.pt",
    },
    # Its candidates at GPD's 8 angles per axis (a superset of the 4): what that LeNet learned
    # (bench classifier generate --hand-search clear-all-axes-8; grasping/weights/README.md).
    "clear-all-axes-8": {
        "finger_clearance_m": 0.003,
        "table_in_search": True,
        "hand_axes": (0, 1, 2),
    },
}
DEFAULT_HAND_SEARCH = "clear-all-axes"
