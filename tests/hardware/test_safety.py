"""Command limits, the way back to zero, and the serial bridge's bytes on a pty."""

from __future__ import annotations

import os

import numpy as np

from softservo.emulator.pty_link import PtyLink
from softservo.hardware.robot_file import ActuatorSettings
from softservo.hardware.safety import CommandLimits, LossTimer
from softservo.hardware.serial_bridge import SerialBridge


def test_clamp_to_range_and_speed():
    limits = CommandLimits(np.array([0.02, 0.02, np.inf]), 0.05, 0.1, min_displacement=-0.005)
    previous = np.array([0.019, 0.0, 0.0])
    out = limits.clamp(np.array([0.05, -0.02, 1.0]), previous)
    np.testing.assert_allclose(out, [0.02, -0.005, 0.005])


def test_path_to_zero_respects_the_speed_and_ends_at_zero():
    limits = CommandLimits(np.full(3, 0.02), 0.05, 0.1)
    start = np.array([0.012, -0.003, 0.0])
    path = limits.path_to_zero(start)
    assert len(path) == 3  # 12 mm at 5 mm per period
    steps = np.diff(np.vstack([start, *path]), axis=0)
    assert np.abs(steps).max() <= limits.max_step + 1e-15
    np.testing.assert_array_equal(path[-1], 0.0)
    assert len(limits.path_to_zero(np.zeros(3))) == 1


def test_loss_timer():
    timer = LossTimer()
    assert timer.update(True, 1.0) == 0.0
    assert timer.update(False, 2.0) == 0.0
    assert timer.update(False, 2.5) == 0.5
    assert timer.update(True, 3.0) == 0.0


def test_serial_bridge_sends_header_then_one_byte_per_cable():
    link = PtyLink()
    try:
        settings = ActuatorSettings(
            "serial-bridge", link.path, 115200, (), 0.01, 0, np.ones(4), "present", 0.05,
            zero_angle_deg=np.array([10.0, 20.0, 30.0, 300.0]),
        )  # fmt: skip
        bridge = SerialBridge(settings)
        np.testing.assert_array_equal(bridge.open(), [10.0, 20.0, 30.0, 300.0])
        bridge.write_goals(np.array([0.0, 90.0, 179.6, 300.0]))
        data = os.read(link.master, 64)
        assert list(data) == [255, 0, 90, 180, 180]  # clamped to the byte range
        bridge.torque_off()
        bridge.close()
    finally:
        link.close()
