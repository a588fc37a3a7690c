"""What a run records and where it shows it: `ViewOptions`, and the viewer's address.

A run always writes its recording (``RUN_DIR/run.rrd``) when rerun-sdk is installed; with a
live view it also streams to a Rerun viewer, spawned on this machine or one already running
elsewhere (``tcp://HOST:PORT`` or ``rerun+http://HOST:PORT/proxy``: `ViewOptions.live`).
"""

from __future__ import annotations

import math
import os
import shutil
import socket
import sys
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlsplit

from softservo.extras import MissingExtraError, missing_extra, require_extra

#: The recording's file in a run folder.
RRD_FILE = "run.rrd"
#: A live view without an address: spawn a viewer on this machine.
SPAWN = "spawn"
#: The port a spawned viewer listens on (Rerun's default).
DEFAULT_PORT = 9876
#: Seconds to wait for a viewer at an address to accept a connection.
CONNECT_TIMEOUT_S = 2.0


class ViewError(ValueError):
    """A viewer address that is malformed or where no viewer answers (names it)."""


@dataclass(frozen=True)
class ViewOptions:
    """How a run is recorded and viewed.

    Attributes
    ----------
    record : bool
        Write ``run.rrd`` in the run folder (when rerun-sdk is installed).
    live : str or None
        None (no live view), `SPAWN`, or a viewer's gRPC URL (`viewer_url`).
    every : int or None
        Log the meshes and cables every N steps (1: every step); points and plots are
        logged every step. None: every step, or on a paced run (hardware, or realtime_hz set)
        every `paced_mesh_interval` steps, so that the recorder's thread does not take the
        loop's core for a mesh frame every period.
    port : int
        The port of a spawned viewer.
    """

    record: bool = True
    live: str | None = None
    every: int | None = None
    port: int = DEFAULT_PORT

    def __post_init__(self) -> None:
        if self.every is not None and (not isinstance(self.every, int) or self.every < 1):
            raise ValueError(
                f"the mesh logging interval must be an integer >= 1, got {self.every!r}"
            )


#: Mesh frames a second of run time a paced run's recording keeps by default: a scrubbed
#: recording needs no more, and at 240 Hz a mesh frame every period cost the hardware loop
#: deadline misses (docs/view.md).
PACED_MESH_FRAMES_HZ = 30.0


def paced_mesh_interval(rate_hz: float | None) -> int:
    """Steps between mesh frames by default: 1 unpaced, else at most `PACED_MESH_FRAMES_HZ`.

    >>> paced_mesh_interval(None), paced_mesh_interval(15.0), paced_mesh_interval(240.0)
    (1, 1, 8)
    """
    if rate_hz is None or not rate_hz > PACED_MESH_FRAMES_HZ:
        return 1
    return math.ceil(rate_hz / PACED_MESH_FRAMES_HZ - 1e-9)


def rerun_available() -> bool:
    """Whether rerun-sdk (the ``view`` extra) can be imported here."""
    try:
        require_extra("view", "the 3-D recording")
    except MissingExtraError:
        return False
    return True


def missing_view(what: str) -> MissingExtraError:
    """The error for `what` needing rerun-sdk, naming the ``view`` extra to install."""
    return missing_extra("view", what, "rerun")


def find_viewer() -> None:
    """Make the Rerun viewer (the ``rerun`` command) findable for Rerun's spawn.

    Rerun looks for ``rerun`` on PATH; an environment's commands are there only when it is
    activated, so the directory of this Python (where rerun-sdk installs the command) is
    added to PATH when ``rerun`` is not found otherwise.

    Raises
    ------
    ViewError
        No ``rerun`` command on PATH nor beside this Python.
    """
    if shutil.which("rerun") is not None:
        return
    here = Path(sys.executable).parent
    if shutil.which("rerun", path=str(here)) is None:
        raise ViewError(
            "no Rerun viewer to spawn: the rerun command is neither on PATH nor beside "
            f"{sys.executable}"
        )
    os.environ["PATH"] = os.pathsep.join([str(here), os.environ.get("PATH", "")])


def viewer_url(address: str) -> str:
    """The gRPC URL of a viewer address given as ``HOST:PORT``, ``tcp://...`` or ``rerun+http://...``.

    Examples
    --------
    >>> viewer_url("tcp://127.0.0.1:9876")
    'rerun+http://127.0.0.1:9876/proxy'
    >>> viewer_url("rerun+http://10.0.0.2:9000/proxy")
    'rerun+http://10.0.0.2:9000/proxy'
    """
    text = address.strip()
    if "://" not in text:
        text = f"tcp://{text}"
    parts = urlsplit(text)
    if parts.scheme not in ("tcp", "rerun", "rerun+http", "rerun+https"):
        raise ViewError(
            f"viewer address {address!r}: expected tcp://HOST:PORT, HOST:PORT or "
            "rerun+http://HOST:PORT/proxy"
        )
    try:
        port = parts.port
    except ValueError:
        port = None
    if not parts.hostname or port is None:
        raise ViewError(f"viewer address {address!r}: it needs a host and a port (HOST:PORT)")
    if parts.scheme == "tcp":
        return f"rerun+http://{parts.netloc}/proxy"
    return text


def check_viewer(url: str, timeout: float = CONNECT_TIMEOUT_S) -> None:
    """Raise `ViewError` unless something accepts a TCP connection at the URL's host and port."""
    parts = urlsplit(url)
    host, port = parts.hostname, parts.port
    try:
        with socket.create_connection((host, port), timeout=timeout):
            pass
    except OSError as exc:
        raise ViewError(
            f"viewer address {url}: no Rerun viewer answers at {host}:{port} "
            f"({exc.strerror or exc}); start one there with `rerun`"
        ) from None
