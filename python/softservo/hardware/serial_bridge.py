"""The byte protocol of SOFA SoftRobots' SerialPortBridgeGeneric (an Arduino drives the servos).

Each period one packet: the header byte (255 by default), then one byte per cable, in the
scene's cable order. A cable's byte maps its servo angle linearly from
``angle_range_deg`` onto ``byte_range`` (both in the robot file); every byte stays below
the header, so the receiving sketch can find the start of a packet. The protocol has no
answer and no torque command: the present position reported is the command sent.

Pressure channels (``[[actuators.cavity]]``, one per scene cavity, after the cables): each
is a 14-bit code, 0..16383, mapping the channel's ``pressure_range`` [low, high] Pa linearly
(a code step is (high - low) / 16383 Pa), sent as two bytes, the high 7 bits then the low
7 bits: both below 128, so below a header >= 128. The board's pressure regulator holds the
pressure it decodes; code 0 is ``low`` (vented when ``low`` is 0).
"""

from __future__ import annotations

import numpy as np
import serial

from softservo.hardware.errors import BusError
from softservo.hardware.robot_file import ActuatorSettings, CavityChannel

#: Highest code of a pressure channel (14 bits: two 7-bit bytes).
PRESSURE_CODES = 2**14 - 1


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


def pressures_to_bytes(pressures: np.ndarray, channels: tuple[CavityChannel, ...]) -> bytes:
    """Two bytes per pressure channel (Pa): its 14-bit code, high 7 bits first, clamped.

    >>> from softservo.hardware.robot_file import CavityChannel
    >>> c = (CavityChannel("a", (0.0, 16383.0), 1e5),)
    >>> list(pressures_to_bytes(np.array([300.0]), c)), list(pressures_to_bytes(np.array([1e6]), c))
    ([2, 44], [127, 127])
    """
    out = bytearray()
    for p, channel in zip(np.asarray(pressures, dtype=np.float64), channels, strict=True):
        lo, hi = channel.pressure_range
        code = int(np.clip(np.rint((p - lo) / (hi - lo) * PRESSURE_CODES), 0, PRESSURE_CODES))
        out += bytes([code >> 7, code & 0x7F])
    return bytes(out)


def bytes_to_pressures(data: bytes, channels: tuple[CavityChannel, ...]) -> np.ndarray:
    """The pressures (Pa) two bytes per channel encode (the board's side of the protocol)."""
    if len(data) != 2 * len(channels):
        raise ValueError(f"{len(channels)} pressure channels need {2 * len(channels)} bytes")
    out = np.empty(len(channels))
    for k, channel in enumerate(channels):
        high, low = data[2 * k], data[2 * k + 1]
        if high > 0x7F or low > 0x7F:
            raise ValueError(f"pressure channel {k}: byte above 127 ({high}, {low})")
        lo, hi = channel.pressure_range
        out[k] = lo + ((high << 7) | low) / PRESSURE_CODES * (hi - lo)
    return out


def packet_size(settings: ActuatorSettings) -> int:
    """Bytes of one packet: the header, one per cable, two per pressure channel."""
    return 1 + int(settings.direction.size) + 2 * len(settings.cavities)


def encode_packet(values: np.ndarray, settings: ActuatorSettings) -> bytes:
    """Header byte, then one byte per cable (servo angles, deg), then the pressures (Pa)."""
    values = np.asarray(values, dtype=np.float64)
    nc = int(settings.direction.size)
    return (
        bytes([settings.header])
        + angles_to_bytes(values[:nc], settings)
        + pressures_to_bytes(values[nc:], settings.cavities)
    )


class SerialBridge:
    """Servos and pressure regulators behind an Arduino running a SerialPortBridgeGeneric sketch.

    Its values are servo angles (deg), then pressures (Pa).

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
        zero_angles = np.zeros(0) if settings.zero_angle_deg is None else settings.zero_angle_deg
        # the cavities start vented: 0 Pa
        self._last = np.concatenate([zero_angles, np.zeros(len(settings.cavities))])
        self.torque_on = False

    @property
    def is_open(self) -> bool:
        """The port is open."""
        return self._serial is not None

    def open(self) -> np.ndarray:
        """Open the port; return the zero angles (deg: delta = 0), then 0 Pa per cavity."""
        try:
            self._serial = serial.Serial(
                self.settings.port, self.settings.baudrate, timeout=0, write_timeout=0.1
            )
        except (serial.SerialException, OSError, ValueError) as exc:
            raise BusError(f"cannot open {self.settings.port}: {exc}") from None
        self.torque_on = True
        return self._last.copy()

    def write_goals(self, values: np.ndarray) -> None:
        """Send one packet: servo angles (deg), then pressures (Pa)."""
        if self._serial is None:
            raise BusError("the serial bridge is not open")
        packet = encode_packet(values, self.settings)
        try:
            self._serial.write(packet)
        except (serial.SerialException, OSError) as exc:
            raise BusError(f"write to {self.settings.port} failed: {exc}") from None
        self._last = np.asarray(values, dtype=np.float64).copy()

    def read_present(self) -> np.ndarray:
        """The angles and pressures last sent (the protocol reports nothing back)."""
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
