"""The simulated robot behind emulated servos and a marker stream (``softservo emulate``).

`EmulatedRobot` puts the scene's simulated robot (`softservo.plant`) behind a Dynamixel
Protocol 2.0 bus on a pseudo-terminal and publishes its sensor's markers over ZeroMQ, so
``softservo run`` with its robot file (`EmulatedRobot.robot_file`) drives it exactly as it
would drive hardware.

The robot advances in lock step with its controller: every sync write of goal positions
is one control period of the simulated robot (servo dynamics, FEM equilibrium, sensor
frame), after which the frame is published; between sync writes the last frame is
published again at the control rate, as a camera keeps streaming a robot at rest. The
present position answered on the bus is the simulated motor position, in ticks.
"""

from __future__ import annotations

import json
import os
import select
import sys
import threading
import time
from pathlib import Path
from typing import IO, Any

import numpy as np

from softservo.emulator import protocol2 as p2
from softservo.emulator.linear_robot import LinearRobot
from softservo.emulator.pty_link import PtyLink
from softservo.emulator.servos import (
    ADDR_GOAL_POSITION,
    ADDR_OPERATING_MODE,
    ADDR_PRESENT_POSITION,
    Fault,
    ServoBus,
)

#: The emulator process's thread switch interval (s), so the bus answers at once.
SWITCH_INTERVAL_S = 2e-4
#: Ticks per turn of the emulated servos when the scene's servos have no encoder.
DEFAULT_TICKS = 4096


def start_ticks(servo_id: int) -> int:
    """Where an emulated servo starts (not 0, so that ``zero = "present"`` matters)."""
    return 2048 + 100 * servo_id


class EmulatedRobot:
    """A simulated robot on an emulated servo bus with a marker publisher.

    Parameters
    ----------
    robot : softservo.plant.SimulatedRobot
        The robot to emulate (its ``dt`` is the control period).
    publish : str
        ZeroMQ endpoint to bind, e.g. ``tcp://127.0.0.1:5555``.
    serial : str or Path, optional
        A link name for the pty ("auto"/None: the pty path only).
    ids : list of int, optional
        Servo ids present (default 1..n_cables; leave one out to emulate a missing servo).
    faults : list of Fault, optional
        Faults to inject.
    record : str or Path, optional
        A JSON-lines file: one line per write on the bus (goals, torque, present position).
    stop_publishing_after : int, optional
        Close the publisher after this many periods (a marker stream that dies).
    unplug_after : int, optional
        Close the pty after this many sync writes of goal positions (the USB adapter
        pulled: the client's reads and writes then fail with EIO).
    tracker : tuple of (numpy.ndarray, numpy.ndarray), optional
        The tracker's pose in the scene, (rotation, position in m): the markers are
        published in its frame (scene = rotation @ tracker + position). Default: the
        scene's frame.
    """

    def __init__(
        self,
        robot: Any,
        publish: str,
        serial: str | Path | None = None,
        ids: list[int] | None = None,
        faults: list[Fault] | None = None,
        record: str | Path | None = None,
        stop_publishing_after: int | None = None,
        unplug_after: int | None = None,
        tracker: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        if robot.scene.cavities:
            where = robot.scene.path or robot.scene.name
            raise ValueError(
                f"{where}: the emulated Dynamixel bus carries cable displacements only; a "
                "scene with [[cavity]] is served behind the serial bridge "
                "(softservo.emulator.bridge_robot)"
            )
        self._setup(robot, publish, serial, record, stop_publishing_after, unplug_after, tracker)
        limits = [c.max_displacement for c in robot.scene.cables]
        self.lowest = float(min(limits)) if np.isfinite(min(limits)) else 0.0
        self.bus = ServoBus(
            list(self.cable_ids if ids is None else ids), start_ticks, faults, self._goal_written
        )

    def _setup(
        self,
        robot: Any,
        publish: str,
        serial: str | Path | None,
        record: str | Path | None,
        stop_publishing_after: int | None,
        unplug_after: int | None,
        tracker: tuple[np.ndarray, np.ndarray] | None,
    ) -> None:
        """What every emulated robot has, whatever its bus: the pty, the publisher, the threads."""
        from camera_tracking.streaming import MarkerPublisher

        self.robot = robot
        actuator = robot.plant_config.actuator
        self.spool_radius = float(actuator.spool_radius)
        self.ticks_per_turn = int(actuator.ticks_per_turn) or DEFAULT_TICKS
        self.max_speed = float(actuator.max_speed)
        self.cable_ids = list(range(1, len(robot.scene.cables) + 1))
        self.publisher = MarkerPublisher(publish)
        self.link = PtyLink(serial)
        self._lock = threading.Lock()
        self._step_due = threading.Event()
        self._stop = threading.Event()
        self._record: IO[str] | None = open(record, "w") if record else None
        self._command = np.zeros(robot.n_actuators)
        self.steps = 0
        self.stop_publishing_after = stop_publishing_after
        self.unplug_after = unplug_after
        self.tracker = tracker
        self.linear = isinstance(robot, LinearRobot)
        self._threads = [
            threading.Thread(target=self._serve_bus, name="bus", daemon=True),
            threading.Thread(target=self._physics, name="physics", daemon=True),
        ]

    @property
    def marker_names(self) -> list[str]:
        """The published marker names (the scene's effectors)."""
        names = getattr(self.robot, "effector_names", None)  # an `ExactRobot`
        return list(names if names is not None else self.robot.plant.robot.effector_names)

    def robot_file(self, rate_hz: float, address: str) -> str:
        """A robot file (TOML, mm) that drives this emulator (`softservo.hardware.robot_file`)."""
        ids = ", ".join(str(i) for i in self.cable_ids)
        return (
            "# Written by softservo emulate: the emulated servos and marker stream.\n"
            'length_unit = "mm"\n\n[actuators]\nbackend = "dynamixel"\n'
            f'port = "{self.link.path}"\nbaudrate = 1000000\nids = [{ids}]\n'
            "timeout_ms = 500.0  # an emulator on a busy machine answers slower than a servo\n"
            f"spool_radius = {self.spool_radius * 1e3!r}\n"
            f"ticks_per_turn = {self.ticks_per_turn}\n"
            f"direction = [{', '.join('1' for _ in self.cable_ids)}]\n"
            'zero = "present"\n'
            f"max_speed = {min(self.max_speed, 1.0) * 1e3!r}\n"
            f"{self._min_displacement_lines()}\n"
            f'[markers]\nsource = "zmq"\naddress = "{address}"\n'
            f'marker = "{self.marker_names[0]}"\n'
            f"stale_after = {3.0 / rate_hz!r}\n\n"
            f"[loop]\nrate_hz = {rate_hz!r}\n"
        )

    def _min_displacement_lines(self) -> str:
        if self.linear:  # a lab's robot file: the default, no cable released past its start
            return ""
        return (
            "# the Diamond's cables stay taut a little below zero (gravity); the emulated\n"
            "# servos go down to -max_displacement, as the simulated robot's do\n"
            f"min_displacement = {-self.lowest * 1e3!r}\n"
        )

    def start(self) -> None:
        """Start serving the bus and publishing."""
        # The bus thread must answer while the physics thread runs Python (a frame being
        # built and published): with the interpreter's default 5 ms switch interval a sync
        # read waited up to that long for the GIL, which no servo would.
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        for thread in self._threads:
            thread.start()

    def close(self) -> None:
        """Stop, close the pty and the publisher."""
        self._stop.set()
        self._step_due.set()
        for thread in self._threads:
            if thread.is_alive():
                thread.join(timeout=5.0)
        self.link.close()
        self.publisher.close()
        if self._record is not None:
            self._record.close()
            self._record = None

    # The bus side.
    def _serve_bus(self) -> None:
        reader = p2.PacketReader()
        fd = self.link.master
        while not self._stop.is_set():
            ready, _, _ = select.select([fd], [], [], 0.05)
            if not ready:
                continue
            try:
                data = os.read(fd, 4096)
            except OSError:
                time.sleep(0.01)  # no client has the pty open
                continue
            for packet in reader.feed(data):
                with self._lock:
                    reply = self.bus.handle(packet)
                    if packet.instruction in (p2.WRITE, p2.SYNC_WRITE):
                        self._write_record(packet.instruction)
                if reply:
                    os.write(fd, reply)
            if self.unplug_after is not None and self.bus.sync_writes >= self.unplug_after:
                with self._lock:
                    self._write_record(p2.SYNC_WRITE, "unplugged")
                self.link.close()  # the adapter is pulled: the client gets EIO
                return

    def _goal_written(self) -> None:
        # Called by the bus under self._lock, as the sync write arrives. The goals are taken
        # now, not when the physics thread next steps: a step may take longer than a period
        # (a large command change), and a torque-off written meanwhile must not cancel a
        # goal the servos received with torque on.
        for k, servo_id in enumerate(self.cable_ids):
            servo = self.bus.servos.get(servo_id)
            if servo is not None and servo.torque:  # torque off: the spool holds
                goal = servo.signed(ADDR_GOAL_POSITION) - start_ticks(servo_id)
                self._command[k] = self._ticks_to_m(goal)
        self._step_due.set()

    def _write_record(self, instruction: int, what: str = "") -> None:
        if self._record is None:
            return
        servos = self.bus.servos
        line = {
            "t": time.time(),
            "instruction": what or ("sync_write" if instruction == p2.SYNC_WRITE else "write"),
            "sync_writes": self.bus.sync_writes,
            "ids": sorted(servos),
            "goal": [servos[i].signed(ADDR_GOAL_POSITION) for i in sorted(servos)],
            "start": [start_ticks(i) for i in sorted(servos)],
            "present": [servos[i].signed(ADDR_PRESENT_POSITION) for i in sorted(servos)],
            "torque": [servos[i].torque for i in sorted(servos)],
            "mode": [servos[i].table[ADDR_OPERATING_MODE] for i in sorted(servos)],
        }
        self._record.write(json.dumps(line) + "\n")
        self._record.flush()

    # The robot side.
    def _ticks_to_m(self, ticks: float) -> float:
        return ticks / self.ticks_per_turn * 2.0 * np.pi * self.spool_radius

    def _physics(self) -> None:
        period = float(self.robot.dt)
        self._publish()
        while not self._stop.is_set():
            if not self._step_due.wait(timeout=period):
                self._publish()  # at rest: keep streaming the last frame
                continue
            self._step_due.clear()
            if self._stop.is_set():
                break
            with self._lock:
                command = self._command.copy()
            self.robot.send(command)
            self.steps += 1
            self._update_present()
            self._publish()

    def _update_present(self) -> None:
        """The servos' Present Position: the simulated motor positions, in ticks."""
        motor = self.robot.truth().actuators.motor
        with self._lock:
            for k, servo_id in enumerate(self.cable_ids):
                servo = self.bus.servos.get(servo_id)
                if servo is not None:
                    turns = motor[k] / (2.0 * np.pi * self.spool_radius)
                    ticks = start_ticks(servo_id) + round(turns * self.ticks_per_turn)
                    servo.set_signed(ADDR_PRESENT_POSITION, ticks)

    def _publish(self) -> None:
        from camera_tracking.frame_result import FrameResult
        from camera_tracking.tracking import MarkerEstimate

        if self.stop_publishing_after is not None and self.steps >= self.stop_publishing_after:
            return  # the stream has died

        m = self.robot.read()
        points = np.asarray(m.position, dtype=np.float64).reshape(-1, 3)
        if self.tracker is not None:  # in the tracker's frame: tracker = R^T (scene - t)
            rotation, position = self.tracker
            points = (points - position) @ rotation
        markers = tuple(
            MarkerEstimate(
                name,
                points[i] if m.valid else np.full(3, np.nan),
                2 if m.valid else 0,
                0.0 if m.valid else float("nan"),
                bool(m.valid),
                float(m.time),
                None if m.valid else float(m.time),
            )
            for i, name in enumerate(self.marker_names)
        )
        frame = FrameResult(self.steps, float(m.time), markers, np.zeros((0, 3)), {})
        self.publisher.publish(frame)
