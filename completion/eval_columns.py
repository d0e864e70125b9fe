"""The columns of a per-view accuracy rows file (`bench completion eval rows`;
completion/view_metrics.py computes them), apart so that readers of the rows (the reports) do not
load torch."""

from __future__ import annotations

from completion.metrics import ACCURACY_FIELDS

# Chamfer and F-score in the partial's normalised frame, then the surface accuracy in mm.
METRICS = ("cd_l2_x1000", "cd_l1_x1000", "fscore_0.01", *ACCURACY_FIELDS)
# The L2 Chamfer x 1000 in the frame the completer learnt to predict in (Table III): a column of
# the rows files, not of the tables.
TRAINED_FRAME_CD = "cd_l2_x1000_trained_frame"
