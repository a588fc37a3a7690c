"""The Dynamixel backend's split sync read: requested after the write, collected later.

`HardwareRobot.send` collects the previous period's answers, writes the goals and requests
the next read, so the servos' round trip overlaps the wait for the next marker frame. The
answers must be the positions at the request, none may be taken for a later read's, and a
servo that never answers is still named.
"""

from __future__ import annotations

import time

import pytest

pytest.importorskip("dynamixel_sdk")

from softservo.emulator import protocol2 as p2
from softservo.emulator.servos import ServoBus
from softservo.hardware.errors import BusError

from .test_packets import LoopbackPort, bus_on


class LatePort(LoopbackPort):
    """A loopback port whose answers reach the host only when `deliver` is called."""

    def __init__(self, bus: ServoBus) -> None:
        super().__init__(bus)
        self.on_the_way = bytearray()
        self.silent: set[int] = set()

    def write(self, data) -> int:
        data = bytes(data)
        self.sent.append(data)
        for packet in self.reader.feed(data):
            answer = self.bus.handle(packet)
            if packet.instruction == p2.SYNC_READ and self.silent:
                answer = b"".join(p for p in _status_packets(answer) if p[4] not in self.silent)
            self.on_the_way += answer
        return len(data)

    def read(self, n: int) -> bytes:
        if not self.replies:
            time.sleep(0.0005)  # as a real port's short blocking read: lets a deliverer run
        return super().read(n)

    def deliver(self) -> None:
        self.replies += self.on_the_way
        self.on_the_way.clear()


def _status_packets(data: bytes) -> list[bytes]:
    packets, k = [], 0
    while k < len(data):
        length = data[k + 5] | data[k + 6] << 8
        packets.append(data[k : k + 7 + length])
        k += 7 + length
    return packets


@pytest.fixture
def late_bus():
    bus, port, servos = bus_on(LatePort)
    bus.is_open = True
    return bus, port, servos


def test_collected_answers_are_the_positions_at_the_request(late_bus):
    bus, port, servos = late_bus
    bus.request_present()
    assert bus.read_pending
    servos.servos[2].set_signed(132, 777)  # moves after the request: not in these answers
    port.deliver()
    assert list(bus.collect_present()) == [1000, 2000, 3000, 4000]
    assert not bus.read_pending


def test_a_read_with_one_pending_never_takes_the_old_answers_for_its_own(late_bus):
    bus, port, servos = late_bus
    bus.request_present()
    port.deliver()
    servos.servos[1].set_signed(132, -5)
    original_write = port.write

    def write_and_deliver(data) -> int:
        n = original_write(data)
        port.deliver()
        return n

    port.write = write_and_deliver
    assert list(bus.read_present()) == [-5, 2000, 3000, 4000]


def test_release_consumes_a_pending_read_so_the_next_read_is_fresh(late_bus):
    bus, port, servos = late_bus
    bus.request_present()
    port.deliver()
    bus.release()
    assert not bus.read_pending and port.replies == bytearray()
    servos.servos[4].set_signed(132, 42)
    bus.request_present()
    port.deliver()
    assert list(bus.collect_present()) == [1000, 2000, 3000, 42]


def test_a_servo_that_never_answers_is_named_within_the_timeout(late_bus):
    bus, port, _ = late_bus
    port.silent = {3}
    bus.request_present()
    time.sleep(0.1)  # the request's own timeout has long passed: collect must re-arm it
    port.deliver()
    t0 = time.perf_counter()
    with pytest.raises(BusError, match="servo 3 did not answer the sync read"):
        bus.collect_present()
    assert time.perf_counter() - t0 < 1.0


def test_answers_arriving_after_the_request_timeout_are_still_collected(late_bus):
    """The timeout runs from the collect, not from the request a period before."""
    import threading

    bus, port, _ = late_bus
    bus.request_present()
    time.sleep(0.1)  # longer than the timeout: a timer started at the request has run out
    threading.Timer(0.01, port.deliver).start()
    assert list(bus.collect_present()) == [1000, 2000, 3000, 4000]


def test_release_keeps_what_the_pending_read_found_wrong(late_bus):
    """A servo silent in the last period is reported by the shutdown, not swallowed."""
    bus, port, _ = late_bus
    port.silent = {2}
    bus.request_present()
    port.deliver()
    bus.release()  # does not raise: the other servos still go back to zero
    assert bus.release_problem is not None and "servo 2 did not answer" in bus.release_problem
    port.silent = set()
    bus.request_present()
    port.deliver()
    bus.release()
    assert bus.release_problem is None
