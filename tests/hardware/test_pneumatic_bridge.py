"""Pressure channels on the serial bridge: robot-file keys, the bytes, the clamp, the way back."""

from __future__ import annotations

import os

import numpy as np
import pytest

import softservo
from softservo.emulator.bridge_robot import decode_values, split_packets
from softservo.emulator.pty_link import PtyLink
from softservo.hardware import RobotFileError, read_robot_file
from softservo.hardware.robot_file import check_against_scene
from softservo.hardware.serial_bridge import (
    PRESSURE_CODES,
    SerialBridge,
    bytes_to_pressures,
    encode_packet,
)

from .test_safety import StillMarkers

BRIDGE = """\
length_unit = "mm"
[actuators]
backend = "serial-bridge"
port = "{port}"

[[actuators.cavity]]
name = "chambers"
pressure_range = [0.0, 100e3]
max_rate = 200e3
max_pressure = 60e3
[markers]
source = "zmq"
[loop]
rate_hz = 20
"""


def write(tmp_path, text):
    path = tmp_path / "bridge.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def pneunet():
    return softservo.find_scene("pneunet")


def test_pressure_channels_in_pa_whatever_the_length_unit(tmp_path, pneunet):
    robot = read_robot_file(write(tmp_path, BRIDGE.format(port="/dev/null")))
    (channel,) = robot.actuators.cavities
    assert channel.name == "chambers" and channel.pressure_range == (0.0, 100e3)
    assert channel.max_rate == 200e3 and channel.max_pressure == 60e3
    assert robot.n_cables == 0 and robot.n_cavities == 1
    check_against_scene(robot, pneunet)


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ('backend = "serial-bridge"', 'backend = "dynamixel"\nids = [1]',
         r"bridge.toml:7: \[\[actuators.cavity\]\] applies to backend = \"serial-bridge\" only"),
        ("pressure_range = [0.0, 100e3]", "pressure_range = [100e3, 0.0]",
         r"bridge.toml:8: \[actuators.cavity\] #0 pressure_range must be \[low, high\] Pa"),
        ("pressure_range = [0.0, 100e3]", "pressure_range = [5e3, 100e3]",
         r"bridge.toml:8: .*pressure_range must include 0 Pa \(low <= 0, got 5000\)"),
        ("max_rate = 200e3", "max_rate = -1.0",
         r"bridge.toml:9: \[actuators.cavity\] #0 max_rate must be > 0"),
        ("max_pressure = 60e3", "max_pa = 60e3",
         r"bridge.toml:10: unknown key '\[actuators.cavity\] #0 max_pa'"),
        ('port = "{port}"', 'port = "{port}"\nheader = 100',
         r"bridge.toml:5: \[actuators\] header must be >= 128 with pressure channels"),
    ],
    ids=["dynamixel", "range", "vent", "rate", "unknown", "header"],
)  # fmt: skip
def test_bad_pressure_channel_keys_name_the_line(tmp_path, old, new, message):
    text = BRIDGE.replace(old, new).format(port="/dev/null")
    with pytest.raises(RobotFileError, match=message):
        read_robot_file(write(tmp_path, text))


def test_channels_that_are_not_the_scenes_cavities_are_refused(tmp_path, pneunet):
    text = BRIDGE.format(port="/dev/null").replace('name = "chambers"', 'name = "bellows"')
    robot = read_robot_file(write(tmp_path, text))
    with pytest.raises(RobotFileError, match=r"bridge.toml:7: .*\['bellows'\] are not scene "):
        check_against_scene(robot, pneunet)
    # a bridge file without the scene's pressure channel
    text = BRIDGE.format(port="/dev/null")
    text = text[: text.index("[[actuators.cavity]]")] + text[text.index("[markers]") :]
    text = text.replace(
        'port = "/dev/null"',
        'port = "/dev/null"\ndirection = [1]\nspool_radius = 1.0\nmax_speed = 1.0',
    )
    with pytest.raises(RobotFileError, match=r"names \[\] are not scene 'pneunet'.*\['chambers'\]"):
        check_against_scene(read_robot_file(write(tmp_path, text)), pneunet)
    dynamixel = (
        '[actuators]\nbackend = "dynamixel"\nport = "/dev/null"\nids = [1]\n'
        'spool_radius = 0.01\nmax_speed = 0.05\n[markers]\nsource = "zmq"\n[loop]\nrate_hz = 9\n'
    )
    with pytest.raises(RobotFileError, match=r"bridge.toml:2: .*Dynamixel backend drives cables"):
        check_against_scene(read_robot_file(write(tmp_path, dynamixel)), pneunet)


def test_the_bytes_of_a_mixed_packet_and_the_boards_reading(tmp_path):
    text = BRIDGE.replace(
        'port = "{port}"',
        'port = "{port}"\nspool_radius = 10.0\n'
        "direction = [1, -1]\nmax_speed = 50.0\nzero_angle_deg = [90.0, 90.0]",
    )
    settings = read_robot_file(write(tmp_path, text.format(port="/dev/null"))).actuators
    packet = encode_packet(np.array([100.0, 45.0, 25e3]), settings)
    code = round(25e3 / 100e3 * PRESSURE_CODES)
    assert list(packet) == [255, 100, 45, code >> 7, code & 0x7F]
    assert bytes_to_pressures(packet[3:], settings.cavities)[0] == pytest.approx(25e3, abs=4.0)
    # the board's side: bytes back to displacements (m) and pressures
    values = decode_values(packet, settings)
    np.testing.assert_allclose(values[:2], [np.radians(10) * 0.01, np.radians(45) * 0.01])
    with pytest.raises(ValueError, match="byte above 127"):
        bytes_to_pressures(bytes([128, 0]), settings.cavities)
    # docs/hardware.md's example: (3 mm, 0 mm, 25 kPa), both cables pulling (+1)
    two = BRIDGE.replace(
        'port = "{port}"',
        'port = "{port}"\nspool_radius = 10.0\n'
        "direction = [1, 1]\nmax_speed = 50.0\nzero_angle_deg = [90.0, 90.0]",
    )
    docs = read_robot_file(write(tmp_path, two.format(port="/dev/null"))).actuators
    angles = 90.0 + np.degrees(np.array([0.003, 0.0]) / 0.010)
    assert encode_packet(np.array([*angles, 25e3]), docs).hex(" ").upper() == "FF 6B 5A 20 00"
    # garbage before a header and a packet cut short by the next header are dropped
    pending = bytearray([7, 8, *packet[:3], *packet, *packet[:2]])
    assert split_packets(pending, 255, len(packet)) == [packet]
    assert list(pending) == list(packet[:2])


def test_pressure_is_clamped_to_rate_and_range_and_vented_at_shutdown(tmp_path, pneunet):
    from softservo.hardware.robot import HardwareRobot

    link = PtyLink()
    try:
        robot_file = read_robot_file(write(tmp_path, BRIDGE.format(port=link.path)))
        robot = HardwareRobot(robot_file, pneunet, None, StillMarkers((-0.098, -0.007, 0.0)), False)
        assert robot.n_actuators == 1 and robot.cable_names == ["chambers"]
        robot.bus = SerialBridge(robot.settings)
        robot.open()
        # 200 kPa/s at 20 Hz: 10 kPa a period; the range: max_pressure 60 kPa
        robot.send(np.array([25e3]))
        packet = os.read(link.master, 64)
        code = round(10e3 / 100e3 * PRESSURE_CODES)
        assert list(packet) == [255, code >> 7, code & 0x7F]
        assert robot.step_log()["command_clamped"] and robot.command_sent[0] == 10e3
        for _ in range(8):
            robot.send(np.array([70e3]))
        assert robot.command_sent[0] == 60e3
        os.read(link.master, 4096)
        done = robot.shutdown("completed")
        assert done["final_command"] == [0.0] and done["return_steps"] == 6  # 60 kPa at 10
        tail = os.read(link.master, 4096)
        assert list(tail[-3:]) == [255, 0, 0]
        codes = [(tail[k + 1] << 7) | tail[k + 2] for k in range(0, len(tail), 3)]
        top = round(0.6 * PRESSURE_CODES)  # 60 kPa
        assert max(np.abs(np.diff([top, *codes]))) <= code + 1
    finally:
        link.close()


@pytest.mark.parametrize("flag", [["--ids", "1"], ["--fault", "1:silent:3"], ["--exact"]])
def test_emulate_refuses_the_servo_options_for_a_pneumatic_scene(capsys, flag):
    from softservo.cli import main

    assert main(["emulate", "pneunet", *flag]) == 2
    err = capsys.readouterr().err
    assert f"{flag[0]} does not apply to pneunet" in err and "serial-bridge board" in err
    assert "Traceback" not in err
