"""Markers from OptiTrack Motive's NatNet data stream (frame-of-data packets over UDP).

Decoded from NatNet's documented packet layout (NatNet 3.x, Motive 2 and 3): a 4-byte
header (message id 7 = frame of data, payload size), then the frame number, the marker
sets (name, markers), the legacy unlabelled markers, the rigid bodies, the skeletons and
the labelled markers, little-endian; only the parts up to the labelled markers are read.

The robot file's ``marker`` picks the effector: a marker set's name (its first marker) or
``"SET/k"`` (its marker k), or an integer, the id of a labelled marker. A labelled marker is
lost when its "occluded" flag is set; a marker-set marker when Motive sends it as
(0, 0, 0). ``address`` is ``host:port`` of the data stream: a multicast group (Motive's
default 239.255.42.99:1511) is joined, any other host is the local address bound. Each
read drains the socket and keeps the newest frame; its age is the time since it arrived.
"""

from __future__ import annotations

import select
import socket
import struct
import time
from dataclasses import dataclass

import numpy as np

from softservo.hardware.markers import MarkerReading
from softservo.hardware.robot_file import MarkerSettings

FRAME_OF_DATA = 7
_OCCLUDED = 0x01


@dataclass(frozen=True)
class NatNetFrame:
    """The parts of one NatNet frame of data that softservo uses (positions in m).

    Attributes
    ----------
    frame : int
        Motive's frame number.
    marker_sets : dict of str to numpy.ndarray
        Marker set name → (n, 3) positions.
    labeled : dict of int to tuple
        Labelled marker id → ((3,) position, occluded).
    """

    frame: int
    marker_sets: dict[str, np.ndarray]
    labeled: dict[int, tuple[np.ndarray, bool]]


class _Cursor:
    def __init__(self, data: bytes, offset: int = 0) -> None:
        self.data, self.at = data, offset

    def take(self, fmt: str) -> tuple:
        values = struct.unpack_from("<" + fmt, self.data, self.at)
        self.at += struct.calcsize("<" + fmt)
        return values

    def string(self) -> str:
        end = self.data.index(b"\0", self.at)
        text = self.data[self.at : end].decode("utf-8", "replace")
        self.at = end + 1
        return text


def decode_frame(packet: bytes) -> NatNetFrame | None:
    """A frame of data, or None for any other NatNet message.

    Raises
    ------
    ValueError
        A frame packet cut short or malformed.
    """
    if len(packet) < 4:
        raise ValueError("NatNet packet shorter than its header")
    message, _size = struct.unpack_from("<HH", packet)
    if message != FRAME_OF_DATA:
        return None
    try:
        c = _Cursor(packet, 4)
        (frame,) = c.take("i")
        sets: dict[str, np.ndarray] = {}
        (n_sets,) = c.take("i")
        for _ in range(n_sets):
            name = c.string()
            (n,) = c.take("i")
            sets[name] = np.array(c.take(f"{3 * n}f"), dtype=np.float64).reshape(n, 3)
        (n_other,) = c.take("i")
        c.take(f"{3 * n_other}f")
        (n_bodies,) = c.take("i")
        for _ in range(n_bodies):
            c.take("i7ffh")  # id, position, quaternion, mean error, params
        (n_skeletons,) = c.take("i")
        for _ in range(n_skeletons):
            _, n_sk_bodies = c.take("ii")
            for _ in range(n_sk_bodies):
                c.take("i7ffh")
        labeled: dict[int, tuple[np.ndarray, bool]] = {}
        (n_labeled,) = c.take("i")
        for _ in range(n_labeled):
            marker_id, x, y, z, _size, params, _residual = c.take("i4fhf")
            labeled[marker_id] = (np.array([x, y, z]), bool(params & _OCCLUDED))
    except (struct.error, ValueError) as exc:
        raise ValueError(f"malformed NatNet frame of data: {exc}") from None
    return NatNetFrame(frame, sets, labeled)


def encode_frame(frame: int, marker_sets: dict[str, np.ndarray], labeled=()) -> bytes:
    """A NatNet 3.x frame of data (for emulators and tests): marker sets and labelled markers.

    ``labeled`` is a sequence of (id, (3,) position, occluded).
    """
    body = bytearray(struct.pack("<i", frame))
    body += struct.pack("<i", len(marker_sets))
    for name, points in marker_sets.items():
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        body += name.encode() + b"\0" + struct.pack("<i", len(points))
        body += struct.pack(f"<{points.size}f", *points.ravel())
    body += struct.pack("<iii", 0, 0, 0)  # unlabelled markers, rigid bodies, skeletons
    body += struct.pack("<i", len(labeled))
    for marker_id, position, occluded in labeled:
        body += struct.pack("<i4fhf", marker_id, *position, 0.01, int(occluded), 0.0)
    body += struct.pack("<i", 0)  # force plates (not read)
    return struct.pack("<HH", FRAME_OF_DATA, len(body)) + bytes(body)


def _parse_address(address: str) -> tuple[str, int]:
    host, _, port = address.rpartition(":")
    try:
        return host or "0.0.0.0", int(port)
    except ValueError:
        raise ValueError(
            f"[markers] address must be host:port for natnet, got {address!r}"
        ) from None


class NatNetMarkers:
    """The effector marker from a NatNet data stream.

    Parameters
    ----------
    settings : MarkerSettings
        Address (host:port), marker, frame transform.
    """

    def __init__(self, settings: MarkerSettings) -> None:
        self.settings = settings
        self._socket: socket.socket | None = None
        self._frame: NatNetFrame | None = None
        self._received = 0.0
        self._new = False  # a frame arrived since the last mark
        self.bad_packets = 0

    def open(self) -> None:
        """Bind the data port (and join the multicast group)."""
        host, port = _parse_address(self.settings.address)
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        multicast = 224 <= int(host.split(".")[0] if host[0].isdigit() else 0) <= 239
        sock.bind(("" if multicast else host, port))
        if multicast:
            group = struct.pack("4s4s", socket.inet_aton(host), socket.inet_aton("0.0.0.0"))
            sock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, group)
        sock.setblocking(False)
        self._socket = sock

    def _drain(self) -> None:
        assert self._socket is not None
        while True:
            try:
                packet = self._socket.recv(65536)
            except (BlockingIOError, InterruptedError):
                return
            try:
                frame = decode_frame(packet)
            except ValueError:
                self.bad_packets += 1
                continue
            if frame is not None:
                self._frame, self._received, self._new = frame, time.time(), True

    def mark(self) -> None:
        """Take what has arrived: `read` then waits for a frame that comes after this call."""
        if self._socket is None:
            raise RuntimeError("NatNetMarkers.mark before open")
        self._drain()
        self._new = False

    def read(self, wait_s: float = 0.0) -> MarkerReading:
        """The newest frame's marker (invalid when occluded, stale, or missing).

        Waits up to ``wait_s`` for a frame that arrives after the last `mark`, as
        `ZmqMarkers.read` does.
        """
        if self._socket is None:
            raise RuntimeError("NatNetMarkers.read before open")
        deadline = time.monotonic() + wait_s
        self._drain()
        while not self._new and (remaining := deadline - time.monotonic()) > 0:
            select.select([self._socket], [], [], remaining)
            self._drain()
        if self._frame is None:
            return MarkerReading(np.full(3, np.nan), False, float("inf"), -1, "no frame yet")
        age = time.time() - self._received
        position, valid, why = self._pick(self._frame)
        if valid and age > self.settings.stale_after:
            valid, why = False, f"stale ({age * 1e3:.0f} ms old)"
        scene = self.settings.to_scene(position) if valid else np.full(3, np.nan)
        return MarkerReading(scene, valid, age, self._frame.frame, why)

    def _pick(self, frame: NatNetFrame) -> tuple[np.ndarray, bool, str]:
        marker = self.settings.marker
        nan = np.full(3, np.nan)
        if isinstance(marker, int):
            if marker not in frame.labeled:
                return nan, False, f"no labelled marker {marker} in the frame"
            position, occluded = frame.labeled[marker]
            return position, not occluded, "marker occluded" if occluded else ""
        name, _, index_text = marker.partition("/")
        index = int(index_text) if index_text.isdigit() else 0
        points = frame.marker_sets.get(name)
        if points is None or index >= len(points):
            return nan, False, f"no marker {marker!r} in the frame"
        position = points[index]
        if not np.any(position) or not np.isfinite(position).all():
            return position, False, "marker not seen"
        return position, True, ""

    def close(self) -> None:
        """Close the socket."""
        if self._socket is not None:
            self._socket.close()
            self._socket = None
