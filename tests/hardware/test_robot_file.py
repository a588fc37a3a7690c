"""Robot files: errors that name file, line and key, before anything is opened or moved."""

from __future__ import annotations

import numpy as np
import pytest

from softservo.cli import main
from softservo.hardware import RobotFileError, read_robot_file
from softservo.hardware.robot_file import check_against_scene

GOOD = """\
length_unit = "mm"
[actuators]
backend = "dynamixel"
port = "{port}"
baudrate = 1000000
ids = [1, 2, 3, 4]
spool_radius = 10.0
ticks_per_turn = 4096
direction = [1, 1, -1, 1]
zero = "present"
max_speed = 50.0
[markers]
source = "zmq"
address = "tcp://127.0.0.1:5555"
marker = "top"
stale_after = 0.05
rotation_deg = [0.0, 0.0, 90.0]
translation = [1.0, 2.0, 3.0]
[loop]
rate_hz = 30
"""


def write(tmp_path, text, name="robot.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_good_file_in_si_units(tmp_path):
    robot = read_robot_file(write(tmp_path, GOOD.format(port="/dev/null")))
    a, m = robot.actuators, robot.markers
    assert a.ids == (1, 2, 3, 4) and a.spool_radius == pytest.approx(0.010)
    assert a.max_speed == pytest.approx(0.050) and list(a.direction) == [1, 1, -1, 1]
    assert robot.rate_hz == 30 and m.marker == "top"
    np.testing.assert_allclose(m.to_scene([1.0, 0.0, 0.0]), [0.001, 1.002, 0.003], atol=1e-12)


def test_new_frame_wait_defaults_to_half_a_period_and_refuses_a_negative_wait(tmp_path):
    assert (
        read_robot_file(write(tmp_path, GOOD.format(port="/dev/null"))).markers.new_frame_wait
        is None
    )
    text = GOOD.format(port="/dev/null").replace("stale_after = 0.05", "new_frame_wait = 0.01")
    assert read_robot_file(write(tmp_path, text)).markers.new_frame_wait == 0.01
    text = text.replace("new_frame_wait = 0.01", "new_frame_wait = -0.01")
    with pytest.raises(RobotFileError, match=r":16: \[markers\] new_frame_wait must be >= 0"):
        read_robot_file(write(tmp_path, text))


def test_unknown_key_names_file_line_and_key(tmp_path):
    text = GOOD.format(port="/dev/null").replace("max_speed = 50.0", "max_sped = 50.0")
    path = write(tmp_path, text)
    with pytest.raises(RobotFileError, match=rf"{path}:11: unknown key '\[actuators\] max_sped'"):
        read_robot_file(path)


def test_bad_value_names_the_key(tmp_path):
    text = GOOD.format(port="/dev/null").replace('backend = "dynamixel"', 'backend = "pwm"')
    with pytest.raises(RobotFileError, match=r":3: \[actuators\] backend must be one of"):
        read_robot_file(write(tmp_path, text))


def test_cable_count_and_port_are_checked_against_the_scene(tmp_path):
    import softservo

    scene = softservo.find_scene("diamond")
    text = GOOD.format(port="/dev/null").replace("ids = [1, 2, 3, 4]", "ids = [1, 2, 3]")
    text = text.replace("direction = [1, 1, -1, 1]", "direction = [1, 1, 1]")
    path = write(tmp_path, text)
    with pytest.raises(RobotFileError, match=r":6: \[actuators\] ids has 3 entries but scene"):
        check_against_scene(read_robot_file(path), scene)
    path = write(tmp_path, GOOD.format(port=tmp_path / "ttyUSB9"))
    with pytest.raises(RobotFileError, match=r":4: \[actuators\] port .*ttyUSB9' does not exist"):
        check_against_scene(read_robot_file(path), scene)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (
            ("baudrate = 1000000", "baudrate = 1000000\nparity = 1"),
            "unknown key '[actuators] parity'",
        ),
        (("ids = [1, 2, 3, 4]", "ids = [1, 2, 3]"), "direction has 4 entries but ids has 3"),
        (('port = "/dev/null"', 'port = "/dev/nonexistent-tty"'), "does not exist"),
    ],
)
def test_run_reports_the_problem_in_one_line(tmp_path, capsys, edit, message):
    text = GOOD.format(port="/dev/null").replace(*edit)
    path = write(tmp_path, text)
    argv = ["run", "diamond", "--robot", str(path), "--out", str(tmp_path / "run"), "--quiet"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and str(path) in err and "Traceback" not in err
    assert not (tmp_path / "run" / "steps.jsonl").exists()
