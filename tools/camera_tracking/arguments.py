"""Checked command-line values, and outputs that appear only when a command succeeds.

The argparse types refuse nonsense at once, naming the option (argparse prefixes
``argument --fps:``): a frame rate of 0, NaN or -30, a threshold outside the 8-bit range,
an image of 0x0 or 100000x100000 pixels. `staged_file` and `staged_folder` write into a
temporary name beside the target and rename it into place only on success, so a failed
command leaves nothing half written behind; `terminate_as_interrupt` makes SIGTERM stop
a command as Ctrl-C does.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import shutil
import signal
import tempfile
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from types import FrameType

#: Smallest and largest image side ``synth`` renders (px); the largest keeps a frame set
#: of a few cameras within a few hundred megabytes.
MIN_IMAGE_SIDE, MAX_IMAGE_SIDE = 16, 4096
#: Grey levels of the 8-bit images the detector works on.
GREY_MAX = 255


def number(
    *, minimum: float | None = None, above: float | None = None, below: float | None = None
) -> Callable[[str], float]:
    """An argparse type: a finite number, optionally ``>= minimum``, ``> above``, ``< below``."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be a finite number, got {text}")
        if minimum is not None and value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum:g}, got {text}")
        if above is not None and value <= above:
            raise argparse.ArgumentTypeError(f"must be > {above:g}, got {text}")
        if below is not None and value >= below:
            raise argparse.ArgumentTypeError(f"must be < {below:g}, got {text}")
        return value

    return parse


def integer(*, minimum: int) -> Callable[[str], int]:
    """An argparse type: an integer ``>= minimum``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
        return value

    return parse


positive = number(above=0.0)
frame_rate = positive
grey_threshold = number(minimum=0.0, below=GREY_MAX)


def image_size(text: str) -> tuple[int, int]:
    """An argparse type: ``WxH`` pixels, each side within [MIN_IMAGE_SIDE, MAX_IMAGE_SIDE]."""
    match = re.fullmatch(r"\s*(\d+)\s*[xX×]\s*(\d+)\s*", text)
    if not match:
        raise argparse.ArgumentTypeError(f"must look like 640x480, got {text!r}")
    size = int(match.group(1)), int(match.group(2))
    if not all(MIN_IMAGE_SIDE <= side <= MAX_IMAGE_SIDE for side in size):
        raise argparse.ArgumentTypeError(
            f"each side must be {MIN_IMAGE_SIDE} to {MAX_IMAGE_SIDE} px, got {text}"
        )
    return size


@contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """SIGTERM raises KeyboardInterrupt in the block, as Ctrl-C does (main thread only).

    A tracking run stopped by ``kill`` then keeps what it tracked, like one stopped by
    Ctrl-C, instead of dying with its output still under a temporary name.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum: int, frame: FrameType | None) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@contextmanager
def staged_file(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed to ``path``."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    # The temporary name ends like the target, for writers that go by the suffix (savefig).
    handle, temp = tempfile.mkstemp(
        dir=target.parent, prefix=f".{target.name}.", suffix=f".part{target.suffix}"
    )
    os.close(handle)
    try:
        yield Path(temp)
        os.replace(temp, target)
    finally:
        Path(temp).unlink(missing_ok=True)


@contextmanager
def staged_folder(path: str | Path) -> Iterator[Path]:
    """Yield a temporary folder beside ``path``; on success its entries replace ``path``'s.

    An entry of ``path`` with the same name as a new one is replaced whole (a camera's
    frames of an earlier render do not mix with the new ones); others are kept.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    temp = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.", suffix=".part"))
    try:
        yield temp
        target.mkdir(exist_ok=True)
        for entry in sorted(temp.iterdir()):
            old = target / entry.name
            if old.is_dir() and not old.is_symlink():
                shutil.rmtree(old)
            entry.replace(old)
    finally:
        shutil.rmtree(temp, ignore_errors=True)
