"""What the ``softservo-track`` commands share: option parsing, output, progress, errors.

Every ``cli_*`` module imports from here and nothing from ``cli`` (which imports them), so
the command line has no import circle. A value that comes from the user's options and is
refused while building objects from them is bad input (`UsageError`, `options`); any other
``ValueError`` escaping a command is a bug and is reported as an internal error.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
from rich.console import Console
from rich.progress import Progress

from .errors import UsageError

PROG = "softservo-track"

console = Console()
err_console = Console(stderr=True)


def one_line(message: object) -> str:
    """Put a message on a single line.

    Examples
    --------
    >>> one_line("cannot read  image.png ")
    'cannot read image.png'
    """
    return " ".join(str(message).split())


@contextmanager
def options() -> Iterator[None]:
    """Objects built inside come from the user's options: their ValueError is bad input.

    Examples
    --------
    >>> try:
    ...     with options():
    ...         float("ten")
    ... except UsageError as exc:
    ...     print(exc)
    could not convert string to float: 'ten'
    """
    try:
        yield
    except (ValueError, KeyError) as exc:
        text = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        raise UsageError(one_line(text)) from None


def add_json(p: argparse.ArgumentParser) -> None:
    """The ``--json`` option every command has."""
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def name_value(text: str, what: str) -> tuple[str, str]:
    """``NAME=VALUE`` → (name, value).

    Examples
    --------
    >>> name_value("cam_0=frames/", "--source")
    ('cam_0', 'frames/')
    """
    name, sep, value = text.partition("=")
    if not sep or not name or not value:
        raise UsageError(f"{what} must look like NAME=VALUE, got {text!r}")
    return name, value


def parse_points(text: str, what: str) -> np.ndarray:
    """``"x,y,z;x,y,z"`` → (n, 3) array (m).

    Examples
    --------
    >>> parse_points("0,0,0.1;0.02,0,0.1", "--markers").shape
    (2, 3)
    """
    try:
        rows = [[float(v) for v in part.split(",")] for part in text.split(";") if part.strip()]
    except ValueError:
        raise UsageError(
            f"{what}: expected numbers like 0,0,0.1;0.02,0,0.1, got {text!r}"
        ) from None
    if not rows or any(len(r) != 3 for r in rows):
        raise UsageError(f"{what}: each point needs x,y,z, got {text!r}")
    return np.array(rows)


def parse_floats(text: str, what: str) -> tuple[float, ...]:
    """``"0,0.1,0.25"`` → (0.0, 0.1, 0.25).

    Examples
    --------
    >>> parse_floats("0,0.1,0.25", "--wand")
    (0.0, 0.1, 0.25)
    """
    try:
        return tuple(float(v) for v in text.split(","))
    except ValueError:
        raise UsageError(f"{what}: expected comma-separated numbers, got {text!r}") from None


@contextmanager
def progress_bar(description: str, total: int | None) -> Iterator[Callable[[], None]]:
    """Show a progress bar on stderr (only on a terminal); yields an ``advance()`` callable."""
    with Progress(console=err_console, transient=True, disable=not err_console.is_terminal) as p:
        task = p.add_task(description, total=total)
        yield lambda: p.advance(task)


def emit(args: argparse.Namespace, summary: dict[str, Any], human: Callable[[], None]) -> None:
    """Print the JSON summary (``--json``) or the human-readable report."""
    if args.json:
        print(json.dumps(plain(summary), allow_nan=False))
    else:
        human()


def plain(value: Any) -> Any:
    """JSON-safe: NumPy to Python, NaN/inf to None.

    Examples
    --------
    >>> plain({"a": np.array([1.0, np.nan]), "b": np.int64(2)})
    {'a': [1.0, None], 'b': 2}
    """
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value
