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


class StillMarkers:
    """A marker source that always sees the effector at one place (``position``, m)."""

    def __init__(self, position=(0.0, 0.0, 0.1)) -> None:
        self.position = np.array(position, dtype=float)

    def open(self) -> None:
        pass

    def mark(self) -> None:
        pass

    def read(self, wait_s=0.0):
        from softservo.hardware.markers import MarkerReading

        return MarkerReading(self.position.copy(), True, 0.001, 1)

    def close(self) -> None:
        pass


def test_robot_on_the_serial_bridge_clamps_and_returns_to_zero(tmp_path):
    import softservo
    from softservo.hardware.robot import HardwareRobot
    from softservo.hardware.robot_file import read_robot_file

    link = PtyLink()
    try:
        path = tmp_path / "bridge.toml"
        path.write_text(
            'length_unit = "mm"\n[actuators]\nbackend = "serial-bridge"\n'
            f'port = "{link.path}"\nspool_radius = 10.0\ndirection = [1, 1, 1, -1]\n'
            "max_speed = 100.0\nzero_angle_deg = [90.0, 90.0, 90.0, 90.0]\n"
            '[markers]\nsource = "zmq"\n[loop]\nrate_hz = 50\n'
        )
        scene = softservo.find_scene("diamond")
        robot = HardwareRobot(read_robot_file(path), scene, None, StillMarkers(), False)
        robot.bus = SerialBridge(robot.settings)
        robot.open()
        assert robot.read().valid
        # 2 mm per period at 100 mm/s and 50 Hz: a 5 mm command is clamped to 2 mm
        robot.send(np.array([0.005, 0.0, -0.001, 0.001]))
        packet = os.read(link.master, 64)
        angle = np.degrees(0.002 / 0.010)
        assert list(packet) == [255, round(90 + angle), 90, 90, round(90 - np.degrees(0.1))]
        assert robot.step_log()["command_clamped"]
        done = robot.shutdown("completed")
        assert done["final_command"] == [0.0, 0.0, 0.0, 0.0] and done["torque_off"]
        tail = os.read(link.master, 256)
        assert list(tail[-5:]) == [255, 90, 90, 90, 90]
    finally:
        link.close()


class UnreachableMarkers(StillMarkers):
    """A marker stream whose server never answers."""

    def open(self) -> None:
        from softservo.hardware.errors import MarkerStreamError

        raise MarkerStreamError("no NatNet server answered at 127.0.0.1:1510")


def test_a_marker_stream_that_cannot_open_is_refused_before_the_servos_are(tmp_path):
    import pytest

    import softservo
    from softservo.hardware.errors import MarkerStreamError
    from softservo.hardware.robot import HardwareRobot
    from softservo.hardware.robot_file import read_robot_file

    link = PtyLink()
    try:
        path = tmp_path / "bridge.toml"
        path.write_text(
            f'[actuators]\nbackend = "serial-bridge"\nport = "{link.path}"\n'
            "spool_radius = 0.01\ndirection = [1, 1, 1, 1]\nmax_speed = 0.1\n"
            '[markers]\nsource = "zmq"\n[loop]\nrate_hz = 50\n'
        )
        robot = HardwareRobot(
            read_robot_file(path), softservo.find_scene("diamond"), None, UnreachableMarkers(),
            False,
        )  # fmt: skip
        robot.bus = SerialBridge(robot.settings)
        with pytest.raises(MarkerStreamError, match=r"127\.0\.0\.1:1510"):
            robot.open()
        assert not robot.bus.is_open  # the port was never opened: no servo was set up
        done = robot.shutdown("set-up failed")
        assert done["return_steps"] == 0 and done["torque_off"]
        os.set_blocking(link.master, False)
        with pytest.raises(BlockingIOError):
            os.read(link.master, 64)  # not one byte reached the servos
    finally:
        link.close()


def test_approach_goes_to_the_initial_command_at_the_speed_limit(tmp_path, monkeypatch):
    """Before the loop, the cables go to the command that takes their slack up."""
    import softservo
    from softservo.hardware import robot as robot_module
    from softservo.hardware.robot import HardwareRobot
    from softservo.hardware.robot_file import read_robot_file

    monkeypatch.setattr(robot_module, "APPROACH_HOLD_S", 0.0)
    link = PtyLink()
    try:
        path = tmp_path / "bridge.toml"
        path.write_text(
            'length_unit = "mm"\n[actuators]\nbackend = "serial-bridge"\n'
            f'port = "{link.path}"\nspool_radius = 10.0\ndirection = [1, 1, 1, 1]\n'
            "max_speed = 100.0\nzero_angle_deg = [90.0, 90.0, 90.0, 90.0]\n"
            '[markers]\nsource = "zmq"\n[loop]\nrate_hz = 50\n'
        )
        robot = HardwareRobot(
            read_robot_file(path), softservo.find_scene("diamond"), None, StillMarkers(), False
        )
        robot.bus = SerialBridge(robot.settings)
        robot.open()
        # 2 mm a period at 100 mm/s and 50 Hz: 5 mm in three goals; 0 stays 0
        assert robot.approach(np.array([0.005, 0.0, 0.001, 0.002])) == 3
        packets = os.read(link.master, 64)
        assert len(packets) == 3 * 5 and packets[::5] == bytes([255, 255, 255])
        assert np.allclose(robot.command_sent, [0.005, 0.0, 0.001, 0.002])
        assert robot.approach(robot.command_sent) == 0  # already there: nothing sent
        robot.shutdown("completed")
    finally:
        link.close()
