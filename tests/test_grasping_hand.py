"""grasping/hand.py agrees with the Menagerie 2F-85; grasping never imports mujoco."""

import subprocess
import sys
from pathlib import Path

import pytest

from grasping.hand import R2F85_BASE_BODY_TO_PINCH_M, HandGeometry

REPO = Path(__file__).resolve().parents[1]


def test_hand_constants_match_menagerie_measurement():
    from assets.kinova_gen3.hand_measurement import measure

    m = measure()
    hand = HandGeometry.robotiq_2f85()
    assert hand.finger_width == pytest.approx(m["finger_width"], abs=1e-4)
    assert hand.hand_height == pytest.approx(m["hand_height"], abs=1e-4)
    assert hand.hand_depth == pytest.approx(m["hand_depth"], abs=1e-4)
    assert hand.base_to_pinch == pytest.approx(m["base_to_pinch"], abs=1e-4)
    assert hand.aperture == pytest.approx(m["aperture_open"], abs=1e-4)
    assert hand.outer_diameter == pytest.approx(m["outer_diameter"], abs=1e-4)
    assert pytest.approx(m["pinch_z"], abs=1e-6) == R2F85_BASE_BODY_TO_PINCH_M
    assert m["aperture_closed"] == pytest.approx(0.0, abs=1e-3)


def test_grasping_does_not_import_mujoco():
    code = (
        "import sys, grasping.detector, grasping.classifier, grasping.synthetic; "
        "assert 'mujoco' not in sys.modules, 'grasping imported mujoco'"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=REPO)


def test_invalid_hand_is_rejected():
    with pytest.raises(ValueError, match="outer_diameter"):
        HandGeometry(0.01, 0.015, 0.05, 0.02, 0.01, 0.085, 0.04, 0.02)
