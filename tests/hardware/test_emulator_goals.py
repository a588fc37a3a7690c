"""The emulator's robot follows every goal its servos received with torque on.

In process (no pty client, no run): instruction packets go straight to the emulated bus, and
the physics thread is started only after them, as when a step outlasts the period.
"""

from __future__ import annotations

import struct
import time

import pytest

from softservo.emulator import protocol2 as p2
from softservo.emulator.robot import EmulatedRobot, start_ticks
from softservo.emulator.servos import ADDR_GOAL_POSITION, ADDR_PRESENT_POSITION, ADDR_TORQUE_ENABLE
from softservo.plant import make_simulated_robot

from .conftest import free_port, quick_scene


def _sync_write(address: int, size: int, values: dict[int, int]) -> p2.Packet:
    params = struct.pack("<HH", address, size)
    for servo_id, value in values.items():
        params += bytes([servo_id]) + value.to_bytes(size, "little", signed=True)
    (packet,) = p2.PacketReader().feed(p2.encode(0xFE, p2.SYNC_WRITE, params))
    return packet


@pytest.fixture
def emulator(tmp_path):
    robot = make_simulated_robot(quick_scene(tmp_path), "ideal", 0.2, 0)
    emulated = EmulatedRobot(robot, f"tcp://127.0.0.1:{free_port()}")
    yield emulated
    emulated.close()


def test_a_goal_written_before_torque_off_is_reached_when_the_step_comes_later(emulator):
    ids = emulator.cable_ids
    goals = {i: start_ticks(i) + 300 for i in ids}  # 4.6 mm on every cable
    with emulator._lock:  # as the bus thread holds it while it handles a packet
        emulator.bus.handle(_sync_write(ADDR_TORQUE_ENABLE, 1, dict.fromkeys(ids, 1)))
        emulator.bus.handle(_sync_write(ADDR_GOAL_POSITION, 4, goals))
        # the run's shutdown switches torque off before the physics thread has stepped
        emulator.bus.handle(_sync_write(ADDR_TORQUE_ENABLE, 1, dict.fromkeys(ids, 0)))
    emulator._threads[1].start()  # the physics alone
    deadline = time.monotonic() + 30.0
    while emulator.steps < 1 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert emulator.steps >= 1, "the physics thread did not step"

    def present() -> dict[int, int]:
        with emulator._lock:
            return {i: emulator.bus.servos[i].signed(ADDR_PRESENT_POSITION) for i in ids}

    # the servos move 10 mm (650 ticks) per 0.2 s period: the 300 ticks are reached (the
    # present position is set just after the step is counted: wait for it briefly)
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline and any(abs(present()[i] - goals[i]) > 2 for i in ids):
        time.sleep(0.01)
    assert all(abs(present()[i] - goals[i]) <= 2 for i in ids), (present(), goals)
