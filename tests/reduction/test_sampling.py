"""The offline sample set: zero first, the box's corners when there are samples enough."""

from __future__ import annotations

import numpy as np
import pytest

from softservo.reduction.sampling import workspace_commands
from softservo.toml_check import SceneError

NAMES = ["a", "b", "c", "d"]


def test_corners_come_after_zero_when_there_are_samples_enough():
    limits = np.array([0.02, 0.01, 0.02, 0.015])
    cmds = workspace_commands(limits, 40, 0, NAMES)
    assert cmds.shape == (40, 4)
    assert np.all(cmds[0] == 0)
    corners = cmds[1:16]
    # Every nonzero corner of the box once: each cable at 0 or at its limit.
    assert np.all((corners == 0) | (corners == limits))
    assert len({tuple(c) for c in corners}) == 15
    inside = cmds[16:]
    assert np.all((inside > 0) & (inside < limits))
    assert len({tuple(c) for c in inside}) == 24


def test_few_samples_stay_inside_the_box():
    limits = np.full(4, 0.02)
    cmds = workspace_commands(limits, 24, 0, NAMES)  # fewer than twice the 16 corners
    assert cmds.shape == (24, 4)
    assert np.all((cmds[1:] > 0) & (cmds[1:] < limits))
    no_corners = workspace_commands(limits, 40, 0, NAMES, corners=False)
    assert np.all((no_corners[1:] > 0) & (no_corners[1:] < limits))


def test_an_unbounded_cable_is_named_and_too_few_samples_refused():
    with pytest.raises(SceneError, match="cable 'c' has no max_displacement"):
        workspace_commands(np.array([0.02, 0.02, np.inf, 0.02]), 40, 0, NAMES)
    with pytest.raises(ValueError, match="samples must be >= 2"):
        workspace_commands(np.full(4, 0.02), 1, 0, NAMES)


def test_face_samples_lie_on_every_face_in_turn():
    limits = np.array([0.02, 0.01, 0.02, 0.015])
    cmds = workspace_commands(limits, 40, 0, NAMES, faces=8)
    faces = cmds[16:24]
    assert np.all((faces >= 0) & (faces <= limits))
    for k, point in enumerate(faces):
        c = k % 4
        assert point[c] == (limits[c] if k >= 4 else 0.0)
        others = np.delete(point, c)
        assert np.all((others > 0) & (others < np.delete(limits, c)))
    inside = cmds[24:]
    assert len(inside) == 16 and np.all((inside > 0) & (inside < limits))
    assert len({tuple(c) for c in cmds}) == 40
