"""Dynamixel X-series servos over Protocol 2.0, through dynamixel-sdk.

At `open`: ping every id (a missing one is an error naming it), torque off, operating
mode 4 (extended position: multi-turn, so a spool can wind more than one turn), torque on,
and the present positions read (the zero when ``zero = "present"``). Each period one
`GroupSyncWrite` of Goal Position (address 116, 4 bytes) and one `GroupSyncRead` of Present
Position (132, 4 bytes), requested after the write and collected at the next period's
start (the servos answer while the loop waits for its next marker frame). A missing answer,
a corrupt one, or a status packet with the alert bit (hardware error) raises `BusError`
naming the servo and the error read from its Hardware Error Status (address 70).
`torque_off` is a sync write too: it needs no answer, so it reaches a servo that stopped
answering. `restore_modes` puts back the operating mode each servo had before `open`.

A port that goes away (the USB adapter pulled: EIO from the device, termios errors from
dynamixel-sdk's flush) raises `BusError` naming the port, once; the bus is then ``lost``
and every later call raises the same error at once instead of touching the device.
"""

from __future__ import annotations

import termios
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
from dynamixel_sdk import (
    COMM_SUCCESS,
    GroupSyncRead,
    GroupSyncWrite,
    PortHandler,
)
from dynamixel_sdk.protocol2_packet_handler import Protocol2PacketHandler

from softservo.hardware.errors import BusError
from softservo.hardware.return_delay import ADDR_RETURN_DELAY
from softservo.hardware.robot_file import ActuatorSettings

ADDR_OPERATING_MODE = 11
ADDR_TORQUE_ENABLE = 64
ADDR_HARDWARE_ERROR = 70
ADDR_GOAL_POSITION = 116
ADDR_PRESENT_POSITION = 132
EXTENDED_POSITION_MODE = 4
#: Bytes on the wire per servo answering a 4-byte sync read (the SDK's timeout per servo).
STATUS_BYTES_PER_READ = 11 + 4
ALERT_BIT = 0x80
#: Longest a read of the port blocks waiting for bytes (s); the SDK loops over such reads.
READ_BLOCK_S = 0.0005
#: What the serial layer raises when the device goes away (pyserial's SerialException is
#: an OSError; dynamixel-sdk's clearPort reaches termios directly).
PORT_ERRORS = (OSError, termios.error)

#: Hardware Error Status bits (address 70) of the X series.
HARDWARE_ERRORS = {
    0x01: "input voltage",
    0x04: "overheating",
    0x08: "motor encoder",
    0x10: "electrical shock",
    0x20: "overload",
}


class _StuffingPacketHandler(Protocol2PacketHandler):
    """Protocol 2.0 handler whose byte stuffing reaches the wire.

    dynamixel-sdk's ``addStuffing`` builds the stuffed packet in a new list that its caller
    ignores, so a packet that needs stuffing (FF FF FD in the parameters) would go out
    unstuffed and a servo would drop it (found by tests/hardware/test_packets.py). This
    one stuffs the caller's list in place.
    """

    def addStuffing(self, packet: list[int]) -> list[int]:
        stuffed = super().addStuffing(list(packet))
        packet[:] = stuffed
        return packet


class _PortWithTimeout(PortHandler):
    """PortHandler whose status-packet timeout is at least the robot file's ``timeout_ms``."""

    packet_timeout: float  # set by PortHandler.setPacketTimeout

    def __init__(self, port_name: str, timeout_ms: float) -> None:
        super().__init__(port_name)
        self.minimum_timeout_ms = float(timeout_ms)

    def setPacketTimeout(self, packet_length: int) -> None:
        super().setPacketTimeout(packet_length)
        self.packet_timeout = max(self.packet_timeout, self.minimum_timeout_ms)


class _SyncReadKeepingErrors(GroupSyncRead):
    """GroupSyncRead that also keeps each status packet's error byte (the SDK drops it)."""

    def rxPacket(self) -> int:
        self.last_result = False
        self.errors: dict[int, int] = {}
        self.answered: list[int] = []
        result = COMM_SUCCESS
        for servo_id in self.data_dict:
            data, result, error = self.ph.readRx(self.port, servo_id, self.data_length)
            if result != COMM_SUCCESS:
                return result
            self.data_dict[servo_id] = data
            self.errors[servo_id] = error
            self.answered.append(servo_id)
        self.last_result = True
        return result


def _signed32(value: int) -> int:
    return value - (1 << 32) if value & 0x80000000 else value


class DynamixelBus:
    """The servos of a robot file's ``[actuators]`` with ``backend = "dynamixel"``.

    Parameters
    ----------
    settings : ActuatorSettings
        Port, baud rate, ids (one per cable, in cable order).
    """

    protocol = "Dynamixel Protocol 2.0"

    def __init__(self, settings: ActuatorSettings) -> None:
        self.settings = settings
        self.ids = list(settings.ids)
        self.port = _PortWithTimeout(settings.port, settings.timeout_ms)
        self.packets = _StuffingPacketHandler()
        self._write = GroupSyncWrite(self.port, self.packets, ADDR_GOAL_POSITION, 4)
        self._read = _SyncReadKeepingErrors(self.port, self.packets, ADDR_PRESENT_POSITION, 4)
        for servo_id in self.ids:
            self._read.addParam(servo_id)
        self.is_open = False
        self.torque_on = False
        self.lost: str | None = None
        #: A sync read was requested and its answers not yet collected.
        self.read_pending = False
        #: What the pending read collected by `release` found wrong, if anything.
        self.release_problem: str | None = None
        #: Operating mode of each servo before `open` changed it.
        self.modes_before: dict[int, int] = {}
        #: Each servo's Return Delay Time as read at `open` (units of 2 µs).
        self.return_delays: dict[int, int] = {}

    @contextmanager
    def _port(self) -> Iterator[None]:
        """Turn the device going away into one `BusError` naming the port."""
        if self.lost is not None:
            raise BusError(self.lost)
        try:
            yield
        except PORT_ERRORS as exc:
            self.port.is_using = False
            self.lost = (
                f"{self.settings.port}: the serial port was lost ({exc}); is the USB adapter "
                "unplugged?"
            )
            raise BusError(self.lost) from None

    def _why(self, result: int) -> str:
        return str(self.packets.getTxRxResult(result))

    def _check(self, servo_id: int, what: str, result: int, error: int) -> None:
        if result != COMM_SUCCESS:
            raise BusError(
                f"servo {servo_id} on {self.settings.port}: {what} failed: {self._why(result)}",
                servo_id,
            )
        if error:
            raise BusError(
                f"servo {servo_id}: {what}: {self._describe_error(servo_id, error)}", servo_id
            )

    def _describe_error(self, servo_id: int, error: int) -> str:
        if not error & ALERT_BIT:
            return str(self.packets.getRxPacketError(error))
        status, result, _ = self.packets.read1ByteTxRx(self.port, servo_id, ADDR_HARDWARE_ERROR)
        if result != COMM_SUCCESS:
            return "hardware error (its Hardware Error Status could not be read)"
        names = [name for bit, name in HARDWARE_ERRORS.items() if status & bit]
        return f"hardware error ({', '.join(names) or f'status 0x{status:02x}'})"

    def open(self) -> np.ndarray:
        """Open the port, ping and set up every servo; return the present positions (ticks)."""
        try:
            opened = self.port.openPort()
        except Exception as exc:  # pyserial raises SerialException (an OSError) or others
            raise BusError(f"cannot open {self.settings.port}: {exc}") from None
        if not opened or not self.port.setBaudRate(self.settings.baudrate):
            raise BusError(f"cannot set {self.settings.port} to {self.settings.baudrate} baud")
        # The SDK opens the port non-blocking and polls it in a loop while it waits for a
        # status packet, which keeps a core busy for the whole wait; a short blocking read
        # waits in the kernel instead and still returns as soon as the bytes asked are there.
        self.port.ser.timeout = READ_BLOCK_S
        self.is_open = True
        with self._port():
            self._set_up()
        return self.read_present()

    def _set_up(self) -> None:
        """Ping every servo, note its operating mode, then extended position mode, torque on."""
        for servo_id in self.ids:
            _, result, error = self.packets.ping(self.port, servo_id)
            if result != COMM_SUCCESS:
                raise BusError(
                    f"servo {servo_id} does not answer on {self.settings.port} "
                    f"({self._why(result)}): check its id, power and cable",
                    servo_id,
                )
            self._check(servo_id, "ping", result, error)
        for servo_id in self.ids:
            mode, result, error = self.packets.read1ByteTxRx(
                self.port, servo_id, ADDR_OPERATING_MODE
            )
            self._check(servo_id, "reading the operating mode", result, error)
            self.modes_before[servo_id] = int(mode)
            delay, result, error = self.packets.read1ByteTxRx(
                self.port, servo_id, ADDR_RETURN_DELAY
            )
            self._check(servo_id, "reading the return delay time", result, error)
            self.return_delays[servo_id] = int(delay)
            for address, value, what in (
                (ADDR_TORQUE_ENABLE, 0, "torque off"),
                (ADDR_OPERATING_MODE, EXTENDED_POSITION_MODE, "extended position mode"),
                (ADDR_TORQUE_ENABLE, 1, "torque on"),
            ):
                result, error = self.packets.write1ByteTxRx(self.port, servo_id, address, value)
                self._check(servo_id, what, result, error)
            self.torque_on = True

    def write_goals(self, ticks: np.ndarray) -> None:
        """One sync write of Goal Position (ticks, one per cable)."""
        self._write.clearParam()
        for servo_id, value in zip(self.ids, ticks, strict=True):
            self._write.addParam(servo_id, list(int(value).to_bytes(4, "little", signed=True)))
        with self._port():
            result = self._write.txPacket()
        if result != COMM_SUCCESS:
            raise BusError(f"sync write of goal positions failed: {self._why(result)}")

    def read_present(self) -> np.ndarray:
        """One sync read of Present Position (ticks, one per cable), answered at once."""
        if self.read_pending:
            self.collect_present()  # an answer still on its way would be taken for this one
        self.request_present()
        return self.collect_present()

    def request_present(self) -> None:
        """Send the sync read of Present Position; `collect_present` takes the answers.

        Split in two so the loop need not wait the servos' round trip: it requests right
        after its goal write and collects at the start of its next send, the answers having
        had the rest of the period to arrive. Nothing else may use the bus in between.
        """
        with self._port():
            result = self._read.txPacket()
        if result != COMM_SUCCESS:
            raise BusError(f"sync read request of present position failed: {self._why(result)}")
        self.read_pending = True

    def collect_present(self) -> np.ndarray:
        """The answers to the last `request_present` (ticks, one per cable).

        Waits from now for answers not yet there, as long as a status packet may take: the
        robot file's ``timeout_ms`` or the SDK's own estimate, whichever is longer.
        """
        self.read_pending = False
        self.port.setPacketTimeout(STATUS_BYTES_PER_READ * len(self.ids))
        with self._port():
            result = self._read.rxPacket()
        if result != COMM_SUCCESS:
            answered = getattr(self._read, "answered", [])
            missing = next((i for i in self.ids if i not in answered), None)
            raise BusError(
                f"servo {missing} did not answer the sync read of present position "
                f"({self._why(result)})",
                missing,
            )
        present = np.empty(len(self.ids))
        for k, servo_id in enumerate(self.ids):
            error = self._read.errors.get(servo_id, 0)
            if error:
                with self._port():
                    why = self._describe_error(servo_id, error)
                raise BusError(f"servo {servo_id}: {why}", servo_id)
            present[k] = _signed32(self._read.getData(servo_id, ADDR_PRESENT_POSITION, 4))
        return present

    def release(self) -> None:
        """Let the port be used again after a transaction cut short (a signal mid-packet).

        A sync read still pending is collected first (its answers would otherwise arrive
        later and be taken for the next read's); what it found wrong (a servo silent or in
        hardware error in the last period) is kept in `release_problem` for the shutdown's
        report, and does not stop what follows (the other servos' return to zero).
        """
        self.release_problem = None
        if self.read_pending and self.is_open and self.lost is None:
            try:
                self.collect_present()
            except BusError as exc:
                self.release_problem = str(exc)
        self.read_pending = False
        self.port.is_using = False
        if self.is_open and self.lost is None:
            with self._port():
                self.port.clearPort()

    def torque_off(self) -> None:
        """Torque off on every servo by one sync write (needs no answer)."""
        group = GroupSyncWrite(self.port, self.packets, ADDR_TORQUE_ENABLE, 1)
        for servo_id in self.ids:
            group.addParam(servo_id, [0])
        with self._port():
            result = group.txPacket()
        if result != COMM_SUCCESS:
            raise BusError(f"sync write of torque off failed: {self._why(result)}")
        self.torque_on = False

    def restore_modes(self) -> list[str]:
        """Each servo back to its operating mode before `open` (torque must be off).

        Returns the problems met (a servo that did not answer, the port lost), one per servo.
        """
        problems = []
        for servo_id, mode in self.modes_before.items():
            if mode == EXTENDED_POSITION_MODE:
                continue
            try:
                with self._port():
                    result, error = self.packets.write1ByteTxRx(
                        self.port, servo_id, ADDR_OPERATING_MODE, mode
                    )
                # the alert bit alone reports a latched hardware error, not this write's
                self._check(
                    servo_id, f"restoring operating mode {mode}", result, error & ~ALERT_BIT
                )
            except BusError as exc:
                problems.append(str(exc))
        return problems

    def close(self) -> None:
        """Close the port (a lost one too, without raising)."""
        if self.is_open:
            self.is_open = False
            try:
                self.port.closePort()
            except PORT_ERRORS:
                pass  # the device is gone: nothing left to close cleanly
