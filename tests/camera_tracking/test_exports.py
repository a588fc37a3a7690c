"""The tracker's public API is exported (its examples run in tests/test_doctests.py)."""

import camera_tracking


def test_public_api_is_exported():
    for name in camera_tracking.__all__:
        assert hasattr(camera_tracking, name)
    for name in ("SyntheticRig", "Tracker", "FrameResult", "MarkerEstimate", "Rig", "Camera"):
        assert name in camera_tracking.__all__
