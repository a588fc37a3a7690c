"""The byte protocol of SOFA SoftRobots' SerialPortBridgeGeneric (an Arduino drives the servos).

Each period one packet: the header byte (255 by default), then one byte per cable, in the
scene's cable order. A cable's byte maps its servo angle linearly from
``angle_range_deg`` onto ``byte_range`` (both in the robot file); every byte stays below
the header, so the receiving sketch can find the start of a packet. The protocol has no
answer and no torque command: the present position reported is the command sent.
"""

from __future__ import annotations

import numpy as np
import serial

from softservo.hardware.errors import BusError
from softservo.hardware.robot_file import ActuatorSettings


def angles_to_bytes(angles_deg: np.ndarray, settings: ActuatorSettings) -> bytes:
    """The payload bytes of servo angles (deg), clamped to the byte range.

    >>> from softservo.hardware.robot_file import ActuatorSettings
    >>> s = ActuatorSettings("serial-bridge", "/dev/null", 115200, (), 0.01, 0,
    ...                      np.ones(2), "present", 0.05)
    >>> list(angles_to_bytes(np.array([0.0, 90.0]), s))
    [0, 90]
    """
    lo_a, hi_a = settings.angle_range_deg
    lo_b, hi_b = settings.byte_range
    scaled = lo_b + (np.asarray(angles_deg, dtype=np.float64) - lo_a) * (hi_b - lo_b) / (
        hi_a - lo_a
    )
    return bytes(int(v) for v in np.clip(np.rint(scaled), lo_b, hi_b))


def encode_packet(angles_deg: np.ndarray, settings: ActuatorSettings) -> bytes:
    """Header byte, then one byte per cable."""
    return bytes([settings.header]) + angles_to_bytes(angles_deg, settings)


class SerialBridge:
    """Servos behind an Arduino running a SerialPortBridgeGeneric sketch.

    Parameters
    ----------
    settings : ActuatorSettings
        Port, baud rate, angle and byte ranges.
    """

    protocol = "SerialPortBridgeGeneric"

    def __init__(self, settings: ActuatorSettings) -> None:
        self.settings = settings
        self.ids = list(range(1, settings.direction.size + 1))
        self._serial: serial.Serial | None = None
        self._last = np.asarray(settings.zero_angle_deg, dtype=np.float64)
        self.torque_on = False

    @property
    def is_open(self) -> bool:
        """The port is open."""
        return self._serial is not None

    def open(self) -> np.ndarray:
        """Open the port; return the zero angles (deg: delta = 0)."""
        try:
            self._serial = serial.Serial(
                self.settings.port, self.settings.baudrate, timeout=0, write_timeout=0.1
            )
        except (serial.SerialException, OSError, ValueError) as exc:
            raise BusError(f"cannot open {self.settings.port}: {exc}") from None
        self.torque_on = True
        return self._last.copy()

    def write_goals(self, angles_deg: np.ndarray) -> None:
        """Send one packet of servo angles (deg)."""
        if self._serial is None:
            raise BusError("the serial bridge is not open")
        packet = encode_packet(angles_deg, self.settings)
        try:
            self._serial.write(packet)
        except (serial.SerialException, OSError) as exc:
            raise BusError(f"write to {self.settings.port} failed: {exc}") from None
        self._last = np.asarray(angles_deg, dtype=np.float64).copy()

    def read_present(self) -> np.ndarray:
        """The angles last sent (the protocol reports nothing back)."""
        return self._last.copy()

    def release(self) -> None:
        """Nothing to release (no transactions)."""

    def torque_off(self) -> None:
        """The protocol has no torque command: the servos hold the last (zero) angles."""
        self.torque_on = False

    def close(self) -> None:
        """Close the port."""
        if self._serial is not None:
            self._serial.close()
            self._serial = None
