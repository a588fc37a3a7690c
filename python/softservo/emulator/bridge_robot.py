"""The simulated robot behind an emulated serial-bridge board (``softservo emulate``, cavities).

A pneumatic robot's pressures cannot travel on Dynamixel servos; a lab's board takes them
over the serial bridge (`softservo.hardware.serial_bridge`): a header byte, one byte per
cable, two per pressure channel, and a pressure regulator on the board. `BridgeRobot`
decodes those packets from a pseudo-terminal, one packet per control period of the
scene's simulated robot (whose regulators stand for the board's), and publishes the
markers as `softservo.emulator.robot.EmulatedRobot` does; it writes the robot file that
drives it. The protocol answers nothing: there is no present position to emulate.
"""

from __future__ import annotations

import json
import os
import select
import time
from pathlib import Path
from typing import Any

import numpy as np

from softservo.emulator.robot import EmulatedRobot
from softservo.hardware.robot_file import ActuatorSettings, CavityChannel
from softservo.hardware.serial_bridge import bytes_to_pressures, packet_size

#: The emulated board's cable servos: the angle at delta = 0 (mid-range: cables may release).
ZERO_ANGLE_DEG = 90.0
#: The emulated regulator's pressure range where the scene sets no upper bound (Pa).
DEFAULT_PRESSURE_RANGE = 200e3
#: Its pressure rate where the simulated regulator has no rate limit (Pa/s).
DEFAULT_MAX_RATE = 1e6


class BridgeRobot(EmulatedRobot):
    """A simulated robot with cavities on an emulated serial bridge, with a marker publisher.

    Parameters are those of `EmulatedRobot` that apply to a bridge (no servo ids, no servo
    faults: the board has neither).
    """

    def __init__(
        self,
        robot: Any,
        publish: str,
        serial: str | Path | None = None,
        record: str | Path | None = None,
        stop_publishing_after: int | None = None,
        unplug_after: int | None = None,
        tracker: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        for cavity in robot.scene.cavities:
            if cavity.control != "pressure":
                raise ValueError(
                    f"{robot.scene.path or robot.scene.name}: cavity {cavity.name!r} is "
                    "volume-controlled; the serial bridge carries pressures only"
                )
        self._setup(robot, publish, serial, record, stop_publishing_after, unplug_after, tracker)
        self.settings = self._settings()
        self.packets = 0

    def _settings(self) -> ActuatorSettings:
        """The board: every cable's servo at mid-range, a regulator per cavity."""
        regulator = self.robot.plant_config.regulator
        rate = float(regulator.max_rate) if np.isfinite(regulator.max_rate) else DEFAULT_MAX_RATE
        channels = tuple(
            CavityChannel(
                c.name,
                (0.0, float(c.max_input) if np.isfinite(c.max_input) else DEFAULT_PRESSURE_RANGE),
                rate,
            )
            for c in self.robot.scene.cavities
        )
        n = len(self.cable_ids)
        return ActuatorSettings(
            "serial-bridge", self.link.path, 115200, (), self.spool_radius, 0, np.ones(n),
            "present", min(self.max_speed, 1.0), zero_angle_deg=np.full(n, ZERO_ANGLE_DEG),
            cavities=channels,
        )  # fmt: skip

    @property
    def servo_ids(self) -> list[int]:
        """The board has no servo ids (the cables' bytes are in the scene's order)."""
        return []

    def robot_file(self, rate_hz: float, address: str) -> str:
        """A robot file (TOML, mm) that drives this board (`softservo.hardware.robot_file`)."""
        s = self.settings
        lines = [
            "# Written by softservo emulate: the emulated serial-bridge board and marker stream.",
            'length_unit = "mm"',
            "",
            "[actuators]",
            'backend = "serial-bridge"',
            f'port = "{self.link.path}"',
        ]
        if self.cable_ids:
            ones = ", ".join("1" for _ in self.cable_ids)
            zeros = ", ".join(repr(ZERO_ANGLE_DEG) for _ in self.cable_ids)
            lines += [
                f"spool_radius = {s.spool_radius * 1e3!r}",
                f"direction = [{ones}]",
                f"max_speed = {s.max_speed * 1e3!r}",
                f"zero_angle_deg = [{zeros}]",
                f"min_displacement = {-s.spool_radius * np.radians(ZERO_ANGLE_DEG) * 1e3!r}",
            ]
        for c in s.cavities:
            lo, hi = c.pressure_range
            lines += [
                "",
                "[[actuators.cavity]]",
                f'name = "{c.name}"',
                f"pressure_range = [{lo!r}, {hi!r}]   # Pa at codes 0 and 16383",
                f"max_rate = {c.max_rate!r}   # Pa/s",
            ]
        lines += [
            "",
            "[markers]",
            'source = "zmq"',
            f'address = "{address}"',
            f'marker = "{self.marker_names[0]}"',
            f"stale_after = {3.0 / rate_hz!r}",
            "",
            "[loop]",
            f"rate_hz = {rate_hz!r}",
        ]
        return "\n".join(lines) + "\n"

    # The bus side.
    def _serve_bus(self) -> None:
        fd = self.link.master
        size = packet_size(self.settings)
        pending = bytearray()
        while not self._stop.is_set():
            ready, _, _ = select.select([fd], [], [], 0.05)
            if not ready:
                continue
            try:
                pending += os.read(fd, 4096)
            except OSError:
                time.sleep(0.01)  # no client has the pty open
                continue
            for packet in split_packets(pending, self.settings.header, size):
                self._packet(packet)
            if self.unplug_after is not None and self.packets >= self.unplug_after:
                self._write_record(None, "unplugged")
                self.link.close()  # the adapter is pulled: the client gets EIO
                return

    def _packet(self, packet: bytes) -> None:
        """One packet: the goals of the next period."""
        with self._lock:
            self._command = decode_values(packet, self.settings)
            self.packets += 1
            self._write_record(None)
        self._step_due.set()

    def _write_record(self, instruction: Any, what: str = "") -> None:
        if self._record is None:
            return
        line = {
            "t": time.time(),
            "instruction": what or "packet",
            "packets": self.packets,
            "command": [float(v) for v in self._command],
        }
        self._record.write(json.dumps(line) + "\n")
        self._record.flush()

    def _update_present(self) -> None:
        """Nothing to report: the protocol has no answer."""


def split_packets(pending: bytearray, header: int, size: int) -> list[bytes]:
    """Whole packets at the front of `pending`, removed from it.

    Bytes before a header, and a packet cut short by a new header, are dropped (the board
    resynchronises).
    """
    out: list[bytes] = []
    while True:
        start = pending.find(bytes([header]))
        if start < 0:
            pending.clear()
            return out
        del pending[:start]
        if len(pending) < size:
            return out
        body = pending[1:size]
        cut = body.find(bytes([header]))
        if cut >= 0:
            del pending[: cut + 1]
            continue
        out.append(bytes(pending[:size]))
        del pending[:size]


def decode_values(packet: bytes, settings: ActuatorSettings) -> np.ndarray:
    """A packet's cable displacements (m) and pressures (Pa): the board's reading of it."""
    nc = int(settings.direction.size)
    lo_a, hi_a = settings.angle_range_deg
    lo_b, hi_b = settings.byte_range
    raw = np.frombuffer(packet[1 : 1 + nc], dtype=np.uint8).astype(np.float64)
    angles = lo_a + (raw - lo_b) * (hi_a - lo_a) / (hi_b - lo_b)
    zero = np.zeros(nc) if settings.zero_angle_deg is None else settings.zero_angle_deg
    delta = settings.direction * np.radians(angles - zero) * settings.spool_radius
    return np.concatenate([delta, bytes_to_pressures(packet[1 + nc :], settings.cavities)])
