"""Real robots: servo backends, live marker streams and the safety around them.

``softservo run SCENE --robot ROBOT.toml`` drives the hardware a robot file describes
(docs/hardware.md) through `HardwareRobot`, a `softservo.interface.RobotInterface`.
"""

from softservo.hardware.errors import BusError, HardwareStop, MarkersLostStop
from softservo.hardware.robot import HardwareRobot, open_robot
from softservo.hardware.robot_file import RobotFile, RobotFileError, read_robot_file

__all__ = [
    "BusError",
    "HardwareRobot",
    "HardwareStop",
    "MarkersLostStop",
    "RobotFile",
    "RobotFileError",
    "open_robot",
    "read_robot_file",
]
